//! `process-<p>.json`: what an agent process leaves for the orchestrator, written when it is
//! connected and again when it stops, and read back through this same type.

use crate::server::ServeCounts;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use swarm_runtime::files::{read_json, write_json_line, FileError};
use swarm_runtime::realtime::RealtimeReport;

/// Raised whenever a field of [`ProcessStatus`] changes meaning or is removed.
pub const PROCESS_STATUS_SCHEMA_VERSION: u32 = 2;

/// One agent process's status.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ProcessStatus {
    pub schema_version: u32,
    /// The agent process's index.
    pub process: usize,
    /// The agent ids it runs.
    pub agents: Vec<u32>,
    /// Its real-time settings, as applied or failed.
    pub realtime: RealtimeReport,
    pub counts: ServeCounts,
    /// Whether it stopped on request (false while running, or if it died).
    pub finished: bool,
    /// When this process started and connected, for the supervisor's rejoin figures.
    #[serde(default)]
    pub startup: Option<Startup>,
}

/// Start-up times of an agent process (ns of `CLOCK_MONOTONIC`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Startup {
    /// Its `main` began.
    pub main_ns: u64,
    /// Its node and every port were up (after reading the scenario and building controllers).
    pub connected_ns: u64,
}

impl ProcessStatus {
    /// The status file of agent process `process` in `dir`.
    pub fn path(dir: &Path, process: usize) -> PathBuf {
        dir.join(format!("process-{process}.json"))
    }

    pub fn write(&self, path: &Path) -> Result<(), FileError> {
        write_json_line(path, "agent process status", self)
    }

    pub fn read(path: &Path) -> Result<ProcessStatus, FileError> {
        read_json(path, "agent process status")
    }
}
