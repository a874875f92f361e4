//! Options a run cannot honour for its scenario, refused before anything starts, each with its
//! rule.

use crate::runner::{Pinning, RunError, RunMode, RunOptions};
use std::time::Duration;

/// The shortest tick a real-time run over processes takes on: the platform's timer wake-ups
/// alone are late by tens of microseconds, and a tick is a wake-up, a measurement batch out
/// and a command batch in per agent process.
pub const MIN_REALTIME_PERIOD_NS: u64 = 100_000;
/// Physics rewrites the liveness the supervisor reads every 5 ms at the fastest: a shorter hang
/// threshold would call a tick in flight a hang.
pub const MIN_HANG_AFTER: Duration = Duration::from_millis(20);

pub(crate) fn check_options(opts: &RunOptions, period_ns: u64) -> Result<(), RunError> {
    check_deadline(opts.deadline_us, period_ns)?;
    check_spin(opts.spin_us, period_ns)?;
    if opts.mode == RunMode::Realtime {
        check_rate(period_ns)?;
    }
    check_hang_after(opts.restart.hang_after, period_ns)?;
    if let Pinning::Cores { physics, agents } = &opts.pinning {
        let usable: Vec<usize> = core_affinity::get_core_ids()
            .unwrap_or_default()
            .iter()
            .map(|c| c.id)
            .collect();
        check_cores("--physics-core", &[*physics], &usable)?;
        check_cores("--agent-cores", agents, &usable)?;
    }
    Ok(())
}

/// Cores the run may pin to: those this process may run on.
fn check_cores(flag: &'static str, asked: &[usize], usable: &[usize]) -> Result<(), RunError> {
    match asked.iter().find(|c| !usable.contains(c)) {
        Some(core) => Err(RunError::Option {
            flag,
            value: core.to_string(),
            rule: format!("this process may run on cores {usable:?} only"),
        }),
        None => Ok(()),
    }
}

/// A deadline is at least 1 us after the release and at most the period: later, the command
/// would be for a tick that is over.
fn check_deadline(deadline_us: Option<u64>, period_ns: u64) -> Result<(), RunError> {
    let Some(us) = deadline_us else {
        return Ok(());
    };
    let fits = us.checked_mul(1000).is_some_and(|ns| ns <= period_ns);
    if us == 0 || !fits {
        return Err(RunError::Option {
            flag: "--deadline-us",
            value: us.to_string(),
            rule: format!(
                "the deadline must be at least 1 us and at most the tick period ({} us), or a command would answer a tick that is over",
                period_ns / 1000
            ),
        });
    }
    Ok(())
}

/// A spin shorter than the period: a longer one would keep physics's core busy for good.
fn check_spin(spin_us: u64, period_ns: u64) -> Result<(), RunError> {
    if spin_us.checked_mul(1000).is_none_or(|ns| ns >= period_ns) {
        return Err(RunError::Option {
            flag: "--spin-us",
            value: spin_us.to_string(),
            rule: format!(
                "the spin before each release must be shorter than the tick period ({} us)",
                period_ns / 1000
            ),
        });
    }
    Ok(())
}

/// A real-time tick no shorter than this runtime can keep.
fn check_rate(period_ns: u64) -> Result<(), RunError> {
    if period_ns < MIN_REALTIME_PERIOD_NS {
        return Err(RunError::Option {
            flag: "simulation.dt",
            value: format!("{} s", period_ns as f64 / 1e9),
            rule: format!(
                "a real-time run over processes needs a tick of at least {} us (the timer's wake-ups alone are late by tens of us); run it with --mode lockstep, or in process with `sim`",
                MIN_REALTIME_PERIOD_NS / 1000
            ),
        });
    }
    Ok(())
}

/// A hang threshold the supervisor can tell from a tick in flight.
fn check_hang_after(hang_after: Duration, period_ns: u64) -> Result<(), RunError> {
    let floor = MIN_HANG_AFTER.max(Duration::from_nanos(period_ns.saturating_mul(2)));
    if hang_after < floor {
        return Err(RunError::Option {
            flag: "--hang-after",
            value: format!("{hang_after:?}"),
            rule: format!(
                "it must be at least {floor:?}: the larger of {MIN_HANG_AFTER:?} (physics rewrites the liveness the supervisor reads every 5 ms at the fastest) and two ticks, or a live process would be killed as hung"
            ),
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_spin_must_be_shorter_than_the_period() {
        assert!(check_spin(0, 1_000_000).is_ok());
        assert!(check_spin(999, 1_000_000).is_ok());
        let e = check_spin(1000, 1_000_000).unwrap_err().to_string();
        assert!(
            e.contains("--spin-us is 1000") && e.contains("shorter than the tick period (1000 us)"),
            "{e}"
        );
        assert!(check_spin(u64::MAX, 1_000_000).is_err());
    }

    #[test]
    fn cores_are_those_of_the_machine() {
        assert!(check_cores("--physics-core", &[1], &[0, 1]).is_ok());
        let e = check_cores("--agent-cores", &[0, 99], &[0, 1])
            .unwrap_err()
            .to_string();
        assert_eq!(
            e,
            "--agent-cores is 99: this process may run on cores [0, 1] only"
        );
    }

    #[test]
    fn a_rate_or_hang_threshold_the_runtime_cannot_keep_is_refused() {
        assert!(check_rate(1_000_000).is_ok());
        assert!(check_rate(100_000).is_ok());
        let e = check_rate(1_000).unwrap_err().to_string();
        assert!(
            e.contains("simulation.dt is 0.000001 s") && e.contains("100 us"),
            "{e}"
        );
        assert!(check_hang_after(Duration::from_millis(200), 1_000_000).is_ok());
        let e = check_hang_after(Duration::from_millis(1), 1_000_000)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("--hang-after is 1ms") && e.contains("at least 20ms"),
            "{e}"
        );
        // At 10 Hz two ticks are longer than 20 ms.
        let e = check_hang_after(Duration::from_millis(150), 100_000_000)
            .unwrap_err()
            .to_string();
        assert!(e.contains("at least 200ms"), "{e}");
    }
}
