//! Terminal output that never panics. `println!` panics when standard output is closed or full
//! (`orchestrator soak ... | head -2`, `> /dev/full`), which would kill the orchestrator mid-run
//! and orphan its processes. These macros write the same text, and a failed write is remembered
//! instead: the run goes on and writes its files, and a command whose output *is* its result
//! (`validate`) can still fail for it.

use std::fmt::Arguments;
use std::io::Write;
use std::sync::atomic::{AtomicBool, Ordering};

static STDOUT_LOST: AtomicBool = AtomicBool::new(false);
static STDERR_LOST: AtomicBool = AtomicBool::new(false);

#[doc(hidden)]
pub fn write_out(args: Arguments) {
    if std::io::stdout().write_fmt(args).is_err() {
        STDOUT_LOST.store(true, Ordering::Relaxed);
    }
}

#[doc(hidden)]
pub fn write_err(args: Arguments) {
    let mut e = std::io::stderr();
    if e.write_fmt(args).and_then(|()| e.flush()).is_err() {
        STDERR_LOST.store(true, Ordering::Relaxed);
    }
}

/// Whether some text meant for standard output could not be written.
pub fn stdout_lost() -> bool {
    STDOUT_LOST.load(Ordering::Relaxed)
}

/// Flushes standard output; false when it cannot take what was written (full, a pipe nobody
/// reads). A standard output closed before start is /dev/null to a Rust program, which takes
/// everything: `validate`'s exit code still says whether the scenario is valid.
pub fn flush_stdout() -> bool {
    if std::io::stdout().flush().is_err() {
        STDOUT_LOST.store(true, Ordering::Relaxed);
    }
    !stdout_lost()
}

/// `print!` that never panics.
#[macro_export]
macro_rules! out {
    ($($t:tt)*) => { $crate::console::write_out(format_args!($($t)*)) };
}

/// `println!` that never panics.
#[macro_export]
macro_rules! outln {
    () => { $crate::console::write_out(format_args!("\n")) };
    ($($t:tt)*) => { $crate::console::write_out(format_args!("{}\n", format_args!($($t)*))) };
}

/// `eprint!` that never panics.
#[macro_export]
macro_rules! err {
    ($($t:tt)*) => { $crate::console::write_err(format_args!($($t)*)) };
}

/// `eprintln!` that never panics.
#[macro_export]
macro_rules! errln {
    () => { $crate::console::write_err(format_args!("\n")) };
    ($($t:tt)*) => { $crate::console::write_err(format_args!("{}\n", format_args!($($t)*))) };
}
