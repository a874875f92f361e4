//! Waiting for a listener's notifications with a timeout that ends when asked.
//!
//! iceoryx2 0.10's Unix-datagram listener times its wait with `SO_RCVTIMEO`, which Linux keeps
//! in scheduler ticks (jiffies): on a kernel built with `HZ = 250` a wait of 500 us returns
//! after 4 to 8 ms. Physics waits for late commands until a deadline a fraction of a period
//! away, so every tick missing a command overran by several periods, and the ticks behind it
//! were coasted. `ppoll` on the listener's socket times with a high-resolution timer instead;
//! the notifications are then collected without blocking, through iceoryx2's own `try_wait`.

use super::EventListener;
use iceoryx2::port::listener::ListenerWaitError;
use iceoryx2::prelude::EventActivation;
use std::time::Duration;

/// Waits up to `timeout` for notifications of `listener` and hands each to `callback`; returns
/// how many it collected (0: the timeout passed, or a signal interrupted the wait). Notifications
/// already pending are collected at once, without waiting.
#[cfg(not(feature = "semaphore-event"))]
pub fn wait_for_notifications<F: FnMut(EventActivation)>(
    listener: &EventListener,
    timeout: Duration,
    mut callback: F,
) -> Result<u64, ListenerWaitError> {
    let pending = listener.try_wait(&mut callback)?;
    if pending > 0 {
        return Ok(pending);
    }
    poll_readable(listener, timeout);
    listener.try_wait(callback)
}

/// The semaphore variant has no socket to poll: its own timed wait (which polls) serves.
#[cfg(feature = "semaphore-event")]
pub fn wait_for_notifications<F: FnMut(EventActivation)>(
    listener: &EventListener,
    timeout: Duration,
    callback: F,
) -> Result<u64, ListenerWaitError> {
    listener.timed_wait(callback, timeout)
}

/// Sleeps until the listener's socket has a datagram to read, `timeout` passes or a signal
/// arrives; which one does not matter, `try_wait` tells.
#[cfg(not(feature = "semaphore-event"))]
fn poll_readable(listener: &EventListener, timeout: Duration) {
    use iceoryx2::prelude::FileDescriptorBased;
    // SAFETY: the descriptor is only polled, never closed or read here; the listener owns it
    // and outlives this call.
    let fd = unsafe { listener.file_descriptor().native_handle() };
    let mut socket = libc::pollfd {
        fd,
        events: libc::POLLIN,
        revents: 0,
    };
    let at_most = libc::timespec {
        tv_sec: timeout.as_secs().min(i32::MAX as u64) as libc::time_t,
        tv_nsec: timeout.subsec_nanos() as libc::c_long,
    };
    // SAFETY: one valid pollfd, a valid timespec, no signal mask change.
    unsafe { libc::ppoll(&mut socket, 1, &at_most, std::ptr::null()) };
}
