//! Restart policy, restart records and the kinds of failure the supervisor acts on.

use agent::status::Startup;
use std::time::Duration;

use serde::{Deserialize, Serialize};

/// What to do when an agent process fails during the run.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RestartMode {
    /// Leave it dead: its robots brake to a safe stop and the run exits non-zero.
    Never,
    /// Start it again, while it fails at most `max_restarts` times within `restart_window`.
    #[default]
    OnFailure,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RestartPolicy {
    pub mode: RestartMode,
    /// Failures per agent process allowed within any `restart_window`: the budget is a rate,
    /// so a process that fails now and then is restarted for ever.
    pub max_restarts: u32,
    pub restart_window: Duration,
    /// Wait before restarting a process that failed again less than a second after its own
    /// start; doubled on each further failure in a row (up to 2 s). A process that ran well
    /// restarts at once.
    pub backoff: Duration,
    /// None of a process's agents accepted for this long while it is alive: hung.
    pub hang_after: Duration,
}

/// How an agent process failed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FailureKind {
    /// It exited or was killed.
    Crash,
    /// It was alive but answered nothing for `--hang-after`, and was killed.
    Hang,
}

/// One failure of an agent process and, if it was restarted, its rejoin.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Restart {
    pub process: usize,
    pub agents: Vec<u32>,
    pub kind: FailureKind,
    /// Injected by `--chaos` (`kill` or `stop`), or `None` for a real failure.
    pub injected: Option<Injection>,
    /// The exit status of the failed process.
    pub status: String,
    /// When it failed: the injection, the last accepted command of a hung process, or (for a
    /// crash) when its exit was seen (ns of `CLOCK_MONOTONIC`).
    pub failed_ns: u64,
    pub detected_ns: u64,
    /// When the new process was started; `None`: not restarted (the budget spent within its
    /// window, or the run over).
    pub spawned_ns: Option<u64>,
    /// The new process's own start-up times, from its status file.
    pub startup: Option<Startup>,
    /// When physics accepted the new process's first command, and at which tick.
    pub first_accepted_ns: Option<u64>,
    pub first_accepted_tick: Option<u64>,
    /// The physics tick at the failure, at the detection and at the new process's start (as
    /// far as the liveness file shows).
    pub failed_tick: u64,
    pub detected_tick: u64,
    pub spawned_tick: Option<u64>,
    /// The same times in ms after the failure: detected, new process started, rejoined (its
    /// first command accepted).
    pub detected_after_ms: f64,
    pub spawned_after_ms: Option<f64>,
    pub rejoined_after_ms: Option<f64>,
    /// For a hang: how long the silent process's serving thread waited for a CPU during its
    /// silence (ms; `None`: the kernel did not say). Near zero for a stopped, blocked or
    /// deadlocked process; a large share of the silence would have been starvation.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub silence_cpu_wait_ms: Option<f64>,
    /// For a hang: the process's scheduler state when it was killed (`T` stopped, `S`
    /// sleeping, `D` blocked in the kernel, `R` running or runnable).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub silence_state: Option<char>,
    /// For a hang: the system call the process was blocked in when killed, with the file its
    /// descriptor names (`recvfrom(fd 7 = socket:[1234])`, `futex`, `running`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub silence_syscall: Option<String>,
}

impl Restart {
    /// Failure -> first accepted command of the new process (ms): the rejoin latency.
    pub fn rejoin_ms(&self) -> Option<f64> {
        self.rejoined_after_ms
    }
}

/// `--hang-after auto`: 40 % of the safe stop's horizon (`safe_stop_after` ticks of
/// `period_ns`), so that a hung process is found and replaced (about 30 ms more) before its
/// robots brake, and never under 30 ms or two ticks nor over 200 ms. A process starved of CPU
/// meanwhile gets three times as long (the supervisor tells starved from hung).
pub fn auto_hang_after(period_ns: u64, safe_stop_after: u32) -> Duration {
    let horizon = Duration::from_nanos(period_ns.saturating_mul(u64::from(safe_stop_after)));
    let floor = Duration::from_millis(30).max(Duration::from_nanos(period_ns.saturating_mul(2)));
    horizon
        .mul_f64(0.4)
        .min(Duration::from_millis(200))
        .max(floor)
}

/// How often physics rewrites the liveness board the supervisor reads: a quarter of the hang
/// threshold, so a hang is seen within a quarter of it, between 5 ms (the board's cost at
/// thousands of agents) and 20 ms.
pub fn liveness_every(hang_after: Duration) -> Duration {
    (hang_after / 4).clamp(Duration::from_millis(5), Duration::from_millis(20))
}

impl Default for RestartPolicy {
    fn default() -> Self {
        RestartPolicy {
            mode: RestartMode::OnFailure,
            max_restarts: 10,
            restart_window: Duration::from_secs(60),
            backoff: Duration::from_millis(10),
            hang_after: Duration::from_millis(200),
        }
    }
}

/// A fault the chaos schedule injects.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Injection {
    /// SIGKILL: a crash.
    Kill,
    /// SIGSTOP: a hang (alive, silent).
    Stop,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_automatic_hang_threshold_replaces_a_process_before_its_robots_brake() {
        let ms = |d: Duration| d.as_secs_f64() * 1e3;
        // 1 kHz, brake after 100 ticks (100 ms): 40 ms.
        assert!((ms(auto_hang_after(1_000_000, 100)) - 40.0).abs() < 1e-9);
        // 100 Hz: the horizon is 1 s; capped at 200 ms.
        assert!((ms(auto_hang_after(10_000_000, 100)) - 200.0).abs() < 1e-9);
        // A short horizon never goes under 30 ms, nor under two ticks.
        assert!((ms(auto_hang_after(1_000_000, 10)) - 30.0).abs() < 1e-9);
        assert!((ms(auto_hang_after(200_000_000, 1)) - 400.0).abs() < 1e-9);
        // The board is read at a quarter of the threshold, within [5, 20] ms.
        assert!((ms(liveness_every(Duration::from_millis(40))) - 10.0).abs() < 1e-9);
        assert!((ms(liveness_every(Duration::from_millis(20))) - 5.0).abs() < 1e-9);
        assert!((ms(liveness_every(Duration::from_millis(200))) - 20.0).abs() < 1e-9);
    }
}
