//! Telling a hung agent process from a starved one. Both are silent; a hung process (stopped,
//! deadlocked, blocked) does not ask for a CPU, while a starved one is runnable and waits for
//! one: the kernel counts that wait per thread (`/proc/<pid>/schedstat`, second field). The
//! supervisor notes the wait each time a process is seen answering, and a silence during
//! which the process's serving thread waited for a CPU a quarter of the time or more is the
//! machine's doing: the process is given [`STARVED_FACTOR`] times the hang threshold before it
//! is called hung. Without schedstat (a kernel built without it) every silence is a hang.

use std::time::Duration;

/// How much longer a starved process is waited for than the hang threshold.
pub const STARVED_FACTOR: u32 = 3;

/// The share of a silence spent waiting for a CPU from which it counts as starvation: 1 / this.
const STARVED_SHARE_DIVISOR: u64 = 4;

/// Nanoseconds the main thread of `pid` has spent runnable but waiting for a CPU, or `None`
/// when the kernel does not say (no such process, no schedstat).
pub fn cpu_wait_ns(pid: u32) -> Option<u64> {
    let text = std::fs::read_to_string(format!("/proc/{pid}/schedstat")).ok()?;
    parse_schedstat_wait(&text)
}

/// The scheduler state of `pid` as `/proc/<pid>/stat` gives it: `R` running or runnable, `S`
/// sleeping, `D` in uninterruptible wait, `T` stopped, ...; `None` when unreadable.
pub fn sched_state(pid: u32) -> Option<char> {
    let text = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    parse_stat_state(&text)
}

/// The state follows the command name, which is in parentheses and may hold anything.
fn parse_stat_state(text: &str) -> Option<char> {
    let after_name = &text[text.rfind(')')? + 1..];
    after_name.split_ascii_whitespace().next()?.chars().next()
}

fn parse_schedstat_wait(text: &str) -> Option<u64> {
    text.split_ascii_whitespace().nth(1)?.parse().ok()
}

/// One process's CPU wait at the last answer the supervisor saw.
#[derive(Clone, Copy, Debug, Default)]
pub struct CpuWaitMark {
    /// The answer's time (ns of `CLOCK_MONOTONIC`).
    answered_ns: u64,
    /// The CPU wait then, if the kernel said.
    wait_ns: Option<u64>,
}

impl CpuWaitMark {
    /// Notes `wait_ns` (read now) when the process has answered since the last note.
    pub fn note_answer(&mut self, answered_ns: u64, wait_ns: impl FnOnce() -> Option<u64>) {
        if answered_ns > self.answered_ns {
            *self = CpuWaitMark {
                answered_ns,
                wait_ns: wait_ns(),
            };
        }
    }

    /// Forgets the old process's figures (a new process starts at zero wait).
    pub fn reset(&mut self) {
        *self = CpuWaitMark::default();
    }

    /// How long the process has waited for a CPU since its last answer, given its wait now.
    pub fn waited_since(&self, wait_now_ns: Option<u64>) -> Option<Duration> {
        Some(Duration::from_nanos(
            wait_now_ns?.saturating_sub(self.wait_ns?),
        ))
    }

    /// Whether a process silent for `quiet_for` since its last answer, whose CPU wait is now
    /// `wait_now_ns`, spent a quarter of that silence or more waiting for a CPU.
    pub fn starved(&self, quiet_for: Duration, wait_now_ns: Option<u64>) -> bool {
        self.waited_since(wait_now_ns).is_some_and(|waited| {
            waited
                .as_nanos()
                .saturating_mul(u128::from(STARVED_SHARE_DIVISOR))
                >= quiet_for.as_nanos()
        })
    }
}

/// The silence after which a process is hung: `hang_after`, or [`STARVED_FACTOR`] times it
/// when it was starved.
pub fn hang_limit(hang_after: Duration, starved: bool) -> Duration {
    if starved {
        hang_after.saturating_mul(STARVED_FACTOR)
    } else {
        hang_after
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    #[test]
    fn the_wait_is_the_second_schedstat_field() {
        assert_eq!(parse_schedstat_wait("160201 121226 2\n"), Some(121_226));
        assert_eq!(parse_schedstat_wait("160201\n"), None);
        assert_eq!(parse_schedstat_wait(""), None);
    }

    #[test]
    fn the_state_follows_the_command_name_whatever_it_holds() {
        assert_eq!(parse_stat_state("42 (agent) S 1 42 42 0"), Some('S'));
        assert_eq!(parse_stat_state("42 (a) b) T 1"), Some('T'));
        assert_eq!(parse_stat_state("42 (agent"), None);
        assert!(sched_state(std::process::id()).is_some());
    }

    #[test]
    fn this_process_has_a_cpu_wait() {
        assert!(cpu_wait_ns(std::process::id()).is_some());
        assert_eq!(cpu_wait_ns(u32::MAX), None);
    }

    #[test]
    fn a_silence_spent_waiting_for_a_cpu_is_starvation_and_one_spent_stopped_is_not() {
        let mut mark = CpuWaitMark::default();
        mark.note_answer(100 * MS, || Some(5 * MS));
        let quiet = Duration::from_millis(40);
        assert!(!mark.starved(quiet, Some(5 * MS)), "stopped: no wait grew");
        assert!(!mark.starved(quiet, Some(14 * MS)), "9 of 40 ms waiting");
        assert!(mark.starved(quiet, Some(15 * MS)), "10 of 40 ms waiting");
        assert!(!mark.starved(quiet, None), "the kernel does not say");
        assert_eq!(hang_limit(quiet, false), quiet);
        assert_eq!(hang_limit(quiet, true), Duration::from_millis(120));
    }

    #[test]
    fn only_a_newer_answer_moves_the_mark() {
        let mut mark = CpuWaitMark::default();
        mark.note_answer(100, || Some(7));
        mark.note_answer(100, || panic!("not read again for the same answer"));
        mark.note_answer(90, || panic!("nor for an older one"));
        assert!(mark.starved(Duration::from_nanos(4), Some(8)));
        mark.reset();
        assert!(
            !mark.starved(Duration::from_nanos(4), Some(8)),
            "no mark, no claim"
        );
    }
}
