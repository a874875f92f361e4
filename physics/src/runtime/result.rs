//! What the physics process leaves for the orchestrator in `physics.json`: how the run ended,
//! the recorder's summary, every counter and the latency histograms' values.

use super::commands::{AgentCounts, FaultEvent};
use super::latency::HistogramData;
use super::{LoopCounts, Pacing};
use crate::RunSummary;
use serde::{Deserialize, Serialize};
use swarm_model::realtime::RealtimeReport;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RunStatus {
    /// Every planned tick ran.
    Completed,
    /// A stop request (SIGINT/SIGTERM) ended the run early.
    Stopped,
    /// The run never started (see `message`).
    StartupFailed,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct PhysicsResult {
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
}

impl PhysicsResult {
    pub fn startup_failed(
        message: String,
        missing_agents: Vec<u32>,
        realtime: RealtimeReport,
    ) -> Self {
        PhysicsResult {
            status: RunStatus::StartupFailed,
            message,
            missing_agents,
            pacing: None,
            period_ns: 0,
            steps_planned: 0,
            counts: LoopCounts::default(),
            summary: None,
            agents: Vec::new(),
            faults: Vec::new(),
            faults_not_kept: 0,
            realtime,
            histograms: Vec::new(),
            loop_wall_time_s: 0.0,
        }
    }

    pub fn read(path: &std::path::Path) -> anyhow::Result<PhysicsResult> {
        let text = std::fs::read_to_string(path)?;
        Ok(serde_json::from_str(&text)?)
    }

    pub fn write(&self, path: &std::path::Path) -> anyhow::Result<()> {
        std::fs::write(path, serde_json::to_string(self)? + "\n")?;
        Ok(())
    }
}
