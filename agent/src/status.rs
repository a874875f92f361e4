//! `host-<h>.json`: what an agent process leaves for the orchestrator, written when it is
//! connected and again when it stops, and read back through this same type.

use crate::host::HostCounts;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use swarm_runtime::files::{read_json, write_json_line, FileError};
use swarm_runtime::realtime::RealtimeReport;

/// Raised whenever a field of [`HostStatus`] changes meaning or is removed.
pub const HOST_STATUS_SCHEMA_VERSION: u32 = 1;

/// One agent process's status.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct HostStatus {
    pub schema_version: u32,
    /// The agent process's index.
    pub host: usize,
    /// The agent ids it hosts.
    pub agents: Vec<u32>,
    /// Its real-time settings, as applied or failed.
    pub realtime: RealtimeReport,
    pub counts: HostCounts,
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

impl HostStatus {
    /// The status file of agent process `host` in `dir`.
    pub fn path(dir: &Path, host: usize) -> PathBuf {
        dir.join(format!("host-{host}.json"))
    }

    pub fn write(&self, path: &Path) -> Result<(), FileError> {
        write_json_line(path, "agent process status", self)
    }

    pub fn read(path: &Path) -> Result<HostStatus, FileError> {
        read_json(path, "agent process status")
    }
}
