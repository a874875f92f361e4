//! `bench.json`: the variants a benchmark runs, one row per variant and remote count, and the machine it ran on.

use crate::contract::cyclictest::CyclictestReport;

use serde::{Deserialize, Serialize};

/// What computes the commands in one variant.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Variant {
    /// Zero inputs at once: the runtime alone.
    Null,
    /// The controller with the exact projection QP solver.
    Projection,
    /// The controller with Clarabel.
    Clarabel,
}

/// Raised whenever a field of `bench.json` changes meaning or is removed.
pub const BENCH_SCHEMA_VERSION: u32 = 1;

/// `bench.json`: every variant's figures with the machine they come from.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BenchReport {
    pub schema_version: u32,
    pub swarm: String,
    pub machine: Machine,
    pub rate_hz: f64,
    pub duration_s: f64,
    pub deadline_us: f64,
    pub rows: Vec<BenchRow>,
    /// `--cyclictest`: what cyclictest measured on the same cores before the variants.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cyclictest: Option<CyclictestReport>,
}

/// One variant's figures. Latencies in microseconds.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BenchRow {
    pub variant: Variant,
    pub agents: usize,
    pub agent_processes: usize,
    pub ticks: u64,
    pub deadline_misses: u64,
    /// The misses charged to the runtime, the platform and the controller.
    #[serde(default)]
    pub runtime_misses: u64,
    #[serde(default)]
    pub platform_misses: u64,
    #[serde(default)]
    pub controller_misses: u64,
    /// Ticks with at least one miss, in % of ticks.
    #[serde(default)]
    pub ticks_missed_pct: f64,
    pub overruns: u64,
    pub tick_p50_us: f64,
    pub tick_p99_us: f64,
    pub tick_p999_us: f64,
    pub tick_max_us: f64,
    pub loop_p50_us: f64,
    pub loop_p99_us: f64,
    pub compute_p99_us: f64,
    pub jitter_p99_us: f64,
    /// CPU time of every process of the run over its wall time, in % of one core.
    pub cpu_pct_of_one_core: f64,
    /// The physics process alone over its loop, in % of one core.
    #[serde(default)]
    pub physics_cpu_pct_of_one_core: f64,
    /// From launch to the first tick (s).
    #[serde(default)]
    pub startup_s: f64,
    /// The physics process's peak resident memory (MiB).
    #[serde(default)]
    pub physics_peak_rss_mib: f64,
    /// Ticks physics itself could not serve (it woke a period or more late) and coasted.
    #[serde(default)]
    pub coasted_ticks: u64,
    /// Ticks the recorder thread did not see (its pool was empty).
    #[serde(default)]
    pub frames_not_recorded: u64,
    /// The platform's floor probed during this variant's run: lateness percentiles and the
    /// share of wake-ups later than the deadline (%).
    #[serde(default)]
    pub floor_p50_us: f64,
    #[serde(default)]
    pub floor_p99_us: f64,
    #[serde(default)]
    pub floor_max_us: f64,
    #[serde(default)]
    pub floor_late_pct: f64,
    pub realtime_failures: Vec<String>,
    /// The sensing margin the worst follower's measured staleness needs at p99, p99.99 and max
    /// (m), and the scenario's delta_safe (m).
    #[serde(default)]
    pub margin_need_m: [f64; 3],
    #[serde(default)]
    pub delta_safe_m: f64,
    /// With `--remote-counts`: the remote agents, the link and what it did.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub remote: Option<crate::contract::bench::RemoteRow>,
}

/// The machine the figures come from.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Machine {
    pub cpu: String,
    pub cores: usize,
    pub kernel: String,
    pub sched_rt_runtime_us: String,
}

/// A bench row's remote figures.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct RemoteRow {
    pub remote_agents: usize,
    /// `loopback`, or the relay's shape.
    pub link: String,
    /// Control loop of the local (iceoryx2) and the remote (Zenoh) agents (us).
    pub local_loop_p50_us: f64,
    pub local_loop_p99_us: f64,
    pub zenoh_loop_p50_us: f64,
    pub zenoh_loop_p99_us: f64,
    pub zenoh_loop_p9999_us: f64,
    pub zenoh_loop_max_us: f64,
    /// Misses charged to the link.
    pub link_misses: u64,
    /// Bytes per second over the link, both ways (kB/s).
    pub link_kbytes_per_s: f64,
}

impl Variant {
    pub fn name(self) -> &'static str {
        match self {
            Variant::Null => "null",
            Variant::Projection => "projection",
            Variant::Clarabel => "clarabel",
        }
    }
}
