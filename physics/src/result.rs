//! What the physics process leaves for the orchestrator in `physics.json`: how the run ended,
//! the recorder's summary, every counter and the latency histograms' values.

use crate::latency::HistogramData;
use crate::pacing::{LoopCounts, Pacing};
use serde::{Deserialize, Serialize};
use swarm_recording::RecordingStats;
use swarm_runtime::files::{read_json, write_json_line, FileError};
use swarm_runtime::realtime::RealtimeReport;
use swarm_world::commands::{AgentCounts, FaultEvent};
use swarm_world::RunSummary;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RunStatus {
    /// Every planned tick ran.
    Completed,
    /// A stop request (SIGINT/SIGTERM) ended the run early.
    Stopped,
    /// The run never started (see `message`).
    StartupFailed,
    /// The physics process died without its result (written by the orchestrator, which
    /// rebuilds what it can from the streamed time series).
    Died,
}

/// Raised whenever a field of [`PhysicsResult`] changes meaning or is removed.
pub const PHYSICS_RESULT_SCHEMA_VERSION: u32 = 1;

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct PhysicsResult {
    pub schema_version: u32,
    pub status: RunStatus,
    pub message: String,
    /// Agents that had not connected, when start-up failed.
    pub missing_agents: Vec<u32>,
    pub pacing: Option<Pacing>,
    pub period_ns: u64,
    pub steps_planned: u64,
    pub counts: LoopCounts,
    pub summary: Option<RunSummary>,
    pub agents: Vec<AgentCounts>,
    pub faults: Vec<FaultEvent>,
    pub faults_not_kept: u64,
    pub realtime: RealtimeReport,
    pub histograms: Vec<HistogramData>,
    /// From the first release to the last tick.
    pub loop_wall_time_s: f64,
    /// How `recording.mcap` went, when the run was recorded.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub recording: Option<RecordingStats>,
    /// Why `misses.csv` is incomplete, if it is.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub misses_error: Option<String>,
    /// What the physics process used over its loop, when it ran one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub usage: Option<LoopUsage>,
}

/// The physics process's own use of the machine over its loop.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct LoopUsage {
    /// When the loop began (`CLOCK_MONOTONIC` ns): the end of start-up.
    pub loop_start_ns: u64,
    /// CPU time of all its threads (tick, recorder, latency binning, liveness) during the
    /// loop (s).
    pub loop_cpu_s: f64,
    /// Its peak resident memory over the whole run (KiB).
    pub peak_rss_kib: u64,
}

impl PhysicsResult {
    /// A run that never started: `missing_agents` did not connect.
    pub fn startup_failed(
        message: String,
        missing_agents: Vec<u32>,
        realtime: RealtimeReport,
    ) -> Self {
        PhysicsResult {
            missing_agents,
            realtime,
            ..PhysicsResult::empty(RunStatus::StartupFailed, message)
        }
    }

    /// A result with `status` and `message` and nothing counted yet.
    pub fn empty(status: RunStatus, message: String) -> Self {
        PhysicsResult {
            schema_version: PHYSICS_RESULT_SCHEMA_VERSION,
            status,
            message,
            missing_agents: Vec::new(),
            pacing: None,
            period_ns: 0,
            steps_planned: 0,
            counts: LoopCounts::default(),
            summary: None,
            agents: Vec::new(),
            faults: Vec::new(),
            faults_not_kept: 0,
            realtime: RealtimeReport::default(),
            histograms: Vec::new(),
            loop_wall_time_s: 0.0,
            recording: None,
            misses_error: None,
            usage: None,
        }
    }

    pub fn read(path: &std::path::Path) -> Result<PhysicsResult, FileError> {
        read_json(path, "physics result")
    }

    pub fn write(&self, path: &std::path::Path) -> Result<(), FileError> {
        write_json_line(path, "physics result", self)
    }
}
