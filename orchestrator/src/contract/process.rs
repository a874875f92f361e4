//! How an agent process ended, as the report keeps it.

use serde::{Deserialize, Serialize};

/// An agent process that ended before it was asked to.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AgentDeath {
    pub process: usize,
    pub agents: Vec<u32>,
    pub pid: u32,
    /// Seconds after launch.
    pub after_s: f64,
    pub status: String,
    /// Whether physics had started ticking.
    pub during_run: bool,
}
