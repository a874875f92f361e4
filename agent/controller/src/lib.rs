//! The formation controller of the paper, as a pure library: a [`Controller`] takes what an
//! agent receives (a [`Measurement`]) and writes its [`Command`], with no clock, I/O or IPC
//! inside. The agent process, the in-process simulator, replay and the tests all call this code.

pub mod cbf;
pub mod config;
pub mod follower;
pub mod input_map;
pub mod leader;
pub mod nominal;
pub mod null;
pub mod qp;
pub mod targets;

pub use config::ControllerConfig;
pub use follower::FollowerController;
pub use leader::LeaderController;
pub use null::NullController;
use swarm_model::messages::{Command, Measurement};

/// One agent's controller. Leaders track the plan, followers run the reach-CBF QP, the null
/// controller answers with zero inputs (the runtime's own cost in benchmarks).
pub trait Controller {
    /// Computes the command answering `measurement` into `command`. Allocation-free, and it
    /// never panics: a step that cannot be computed as the paper says is reported in the
    /// command's diagnostics.
    fn step(&mut self, measurement: &Measurement, command: &mut Command);
}

/// Why a controller could not be built.
#[derive(Debug, thiserror::Error)]
pub enum ControllerError {
    /// Clarabel refused the QP's fixed structure.
    #[error("agent {id}: cannot set up the Clarabel QP solver")]
    Solver {
        id: u32,
        #[source]
        source: clarabel::solver::SolverError,
    },
    /// The scenario gives a follower no reference pair (it was not validated).
    #[error("agent {id} is a follower without references: the scenario was not validated")]
    NoReferences { id: u32 },
    /// No agent at this index.
    #[error("the scenario has no agent at index {index} ({agents} agents)")]
    NoAgent { index: usize, agents: usize },
}

/// The paper's controller for the agent `config` describes: a leader's tracking or a follower's
/// reach-CBF QP.
pub fn formation_controller(
    config: &ControllerConfig,
) -> Result<Box<dyn Controller>, ControllerError> {
    Ok(match &config.role {
        config::RoleConfig::Leader(l) => Box::new(LeaderController::new(config, l)),
        config::RoleConfig::Follower(f) => Box::new(FollowerController::new(config, f)?),
    })
}
