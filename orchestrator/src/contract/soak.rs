//! `soak.json`: the samples of a soak run, the trends over them, and its limits.

use crate::contract::bench::Machine;
use crate::contract::restart::Restart;
use physics::telemetry::LiveStatus;

use crate::contract::report::RealtimeSection;
use serde::{Deserialize, Serialize};

/// One process's resident memory and open files at one sample.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ProcessSample {
    pub process: String,
    pub pid: u32,
    pub rss_kib: u64,
    pub open_files: usize,
}

/// Everything sampled at one status period.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Sample {
    /// Seconds since launch.
    pub t_s: f64,
    pub status: Option<LiveStatus>,
    pub processes: Vec<ProcessSample>,
    /// Agent-process failures so far, and the last rejoin latency (ms) of a restarted one.
    #[serde(default)]
    pub restarts: usize,
    #[serde(default)]
    pub last_rejoin_ms: Option<f64>,
    /// The misses explained so far (those physics has written out).
    #[serde(default)]
    pub misses: Option<crate::contract::misses::MissSplit>,
}

/// Per process: the first and the last sample's memory and open files, and the growth.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ProcessTrend {
    pub process: String,
    pub first_rss_kib: u64,
    pub last_rss_kib: u64,
    pub max_rss_kib: u64,
    pub rss_growth_pct: f64,
    pub first_open_files: usize,
    pub last_open_files: usize,
}

/// Raised whenever a field of `soak.json` changes meaning or is removed.
pub const SOAK_SCHEMA_VERSION: u32 = 2;

/// `soak.json`: the soak's samples, trends, limits and verdict. Documented field by field in
/// `docs/OUTPUTS.md`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SoakReport {
    pub schema_version: u32,
    pub scenario: String,
    pub machine: Machine,
    pub realtime: Option<RealtimeSection>,
    pub duration_s: f64,
    pub status_every_s: f64,
    pub ticks: u64,
    pub deadline_misses: u64,
    /// The misses by whom they are charged to (`runtime` is the headline).
    #[serde(default)]
    pub misses: crate::contract::misses::MissSplit,
    pub min_log10_det_bff: f64,
    pub rigidity_lost_intervals: Vec<[f64; 2]>,
    pub processes: Vec<ProcessTrend>,
    pub samples: Vec<Sample>,
    /// The injected fault schedule, if any.
    pub chaos: Option<ChaosSpec>,
    /// Every agent-process failure with its rejoin figures (as `report.json`'s
    /// `runtime.restarts`).
    pub faults: Vec<Restart>,
    pub shared_memory_files: SharedMemoryFiles,
    pub limits: Limits,
    pub failures: Vec<String>,
    pub passed: bool,
}

/// iceoryx2's files on the host before and after the soak.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SharedMemoryFiles {
    pub before: usize,
    pub after: usize,
    /// Files of the run's own iceoryx2 domain present after the soak.
    pub left_by_the_run: Vec<String>,
    /// Files present after the soak that were not before it, of other runs' domains (runs
    /// beside it on the host): not the soak's, so no failure.
    #[serde(default)]
    pub new_of_other_runs: usize,
}

/// The pass/fail limits a `run` or a `soak` is held to (`soak.json` `limits`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Limits {
    pub max_deadline_misses: Option<u64>,
    #[serde(default)]
    pub max_runtime_misses: Option<u64>,
    #[serde(default)]
    pub max_rejoin_ms: Option<f64>,
    /// Soak only: resident memory growth of any process, first sample to last (%).
    pub max_rss_growth_pct: Option<f64>,
    pub require_rigid: bool,
    /// Fail when the worst control-loop latency needs more sensing margin than `delta_safe`.
    #[serde(default)]
    pub require_margin: bool,
    /// Fail when two robots, or a robot and an obstacle, came within the `[safety]` radius.
    #[serde(default)]
    pub require_safe: bool,
    /// Fail a real-time run whose physics coasted more than this share of its ticks (%).
    #[serde(default = "default_max_coasted_pct")]
    pub max_coasted_pct: f64,
}

/// A real-time run that coasted more of its ticks than this (physics itself late by a period
/// or more) did not run at its rate.
pub const DEFAULT_MAX_COASTED_PCT: f64 = 10.0;

fn default_max_coasted_pct() -> f64 {
    DEFAULT_MAX_COASTED_PCT
}

impl Default for Limits {
    /// No limit but the coasting one, which every real-time run is held to.
    fn default() -> Self {
        Limits {
            max_deadline_misses: None,
            max_runtime_misses: None,
            max_rejoin_ms: None,
            max_rss_growth_pct: None,
            require_rigid: false,
            require_margin: false,
            require_safe: false,
            max_coasted_pct: DEFAULT_MAX_COASTED_PCT,
        }
    }
}

/// The schedule as given on the command line.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ChaosSpec {
    pub kill_every_s: f64,
    pub hang_every_s: Option<f64>,
    pub seed: u64,
}
