//! Stop requests by signal. SIGINT, SIGTERM and SIGHUP (a closed terminal) set a flag that the
//! loops poll between ticks, so a run always ends at a tick boundary and still writes its
//! outputs.

use std::sync::atomic::{AtomicBool, Ordering};

static STOP: AtomicBool = AtomicBool::new(false);

extern "C" fn on_signal(_: libc::c_int) {
    STOP.store(true, Ordering::SeqCst);
}

/// Installs the handler for SIGINT, SIGTERM and SIGHUP. Without SA_RESTART, so a blocking wait
/// returns early and the loop sees the request at once.
pub fn install_stop_handler() {
    for signal in [libc::SIGINT, libc::SIGTERM, libc::SIGHUP] {
        // SAFETY: `on_signal` only stores to an atomic, which is async-signal-safe; the
        // sigaction struct is fully initialised before use.
        unsafe {
            let mut action: libc::sigaction = std::mem::zeroed();
            action.sa_sigaction = on_signal as extern "C" fn(libc::c_int) as libc::sighandler_t;
            libc::sigemptyset(&mut action.sa_mask);
            libc::sigaction(signal, &action, std::ptr::null_mut());
        }
    }
}

/// True once SIGINT, SIGTERM or SIGHUP arrived (or [`request_stop`] was called).
pub fn stop_requested() -> bool {
    STOP.load(Ordering::Relaxed)
}

/// Requests a stop from inside the process.
pub fn request_stop() {
    STOP.store(true, Ordering::SeqCst);
}

/// Asks the kernel to send SIGTERM to this process when its parent dies, so agents and physics
/// never outlive an orchestrator that was killed. Checks for a parent already gone.
pub fn exit_with_parent() {
    // SAFETY: prctl with integer arguments; getppid cannot fail.
    unsafe {
        libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM as libc::c_ulong);
        // Set after the parent may already have died: then init (pid 1) adopted us.
        if libc::getppid() == 1 {
            request_stop();
        }
    }
}
