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
}

impl Restart {
    /// Failure -> first accepted command of the new process (ms): the rejoin latency.
    pub fn rejoin_ms(&self) -> Option<f64> {
        self.rejoined_after_ms
    }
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
