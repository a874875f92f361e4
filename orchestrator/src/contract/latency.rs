//! `latency.json`: percentiles and deadline misses per agent and overall, and the floor beside them.

use crate::contract::misses::MissSplit;
use physics::Pacing;
use std::collections::BTreeMap;
use swarm_runtime::realtime::RealtimeReport;
use swarm_world::commands::RejectionCounts;

use serde::{Deserialize, Serialize};

/// Raised whenever a field of `latency.json` changes meaning or is removed.
pub const LATENCY_SCHEMA_VERSION: u32 = 1;

/// `latency.json`: every histogram's figures per agent and overall, in nanoseconds of
/// `CLOCK_MONOTONIC`, with the deadline misses. Documented field by field in `docs/OUTPUTS.md`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LatencyReport {
    pub schema_version: u32,
    /// Always `ns`.
    pub unit: String,
    pub clock: String,
    pub pacing: Option<Pacing>,
    pub period_ns: u64,
    pub ticks: u64,
    pub overruns: u64,
    pub deadline_misses: u64,
    /// Histogram name -> what it measures, from which timestamp to which.
    pub definitions: BTreeMap<String, String>,
    /// Histogram name -> figures over every agent (merged) or of the tick.
    pub overall: BTreeMap<String, LatencyStats>,
    /// Agent id -> its histograms' figures and command counts.
    pub agents: BTreeMap<String, AgentLatency>,
    /// The platform's own timer floor measured in the same run, when it was.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub floor: Option<FloorReport>,
    /// Every missed agent-tick by whom it is charged to and why (`misses.csv` lists each).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub misses: Option<MissSplit>,
}

/// One histogram's figures (ns).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct LatencyStats {
    pub count: u64,
    pub p50_ns: u64,
    pub p90_ns: u64,
    pub p99_ns: u64,
    pub p99_9_ns: u64,
    pub p99_99_ns: u64,
    pub max_ns: u64,
    pub mean_ns: f64,
}

/// One agent's histograms (`control_loop`, `agent_wake`, `agent_compute`) and command counts.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AgentLatency {
    #[serde(flatten)]
    pub histograms: BTreeMap<String, LatencyStats>,
    pub deadline_misses: u64,
    pub late_discarded: u64,
    pub rejected: u64,
    pub rejections: RejectionCounts,
    pub safe_stop_ticks: u64,
}

/// The percentiles every table reports.
pub const PERCENTILES: [(&str, f64); 5] = [
    ("p50", 50.0),
    ("p90", 90.0),
    ("p99", 99.0),
    ("p99_9", 99.9),
    ("p99_99", 99.99),
];

/// The name of the platform floor's histogram.
pub const FLOOR_KIND: &str = "platform_floor";

/// `latency.json`'s account of the platform floor.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FloorReport {
    /// The probe's period (the tick's) and the deadline its wake-ups are held to (the run's
    /// command deadline; none in lockstep).
    pub period_ns: u64,
    pub deadline_ns: Option<u64>,
    /// Wake-ups later than the deadline, over every core, and their share of all wake-ups.
    pub late_wakeups: u64,
    pub late_fraction: f64,
    /// Tick periods in which the probe of at least one core woke later than the deadline, and
    /// their share of the periods probed: what the platform alone would make the run miss, the
    /// figure to hold the run's share of ticks with a miss against.
    #[serde(default)]
    pub late_periods: u64,
    #[serde(default)]
    pub late_period_fraction: f64,
    /// Core -> its probe's figures.
    pub cores: BTreeMap<String, LatencyStats>,
    /// Each probe's pinning and priority, applied or not.
    pub settings: Vec<RealtimeReport>,
}
