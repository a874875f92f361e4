//! The formation controller of the paper, as a pure library: a [`Controller`] takes what an
//! agent receives (a [`Measurement`]) and writes its [`Command`], with no clock, I/O or IPC
//! inside. The agent process, the in-process simulator, replay and the tests all call this code.
//!
//! Without its default `clarabel` feature the crate is `#![no_std]` and never allocates: a
//! follower solves its QP with the exact projection, and [`FormationController`] holds either
//! role by value. That build is what an onboard computer embeds.

#![cfg_attr(not(feature = "std"), no_std)]

#[cfg(feature = "clarabel")]
extern crate alloc;

pub mod cbf;
pub mod follower;
pub mod input_map;
pub mod leader;
pub mod nominal;
pub mod null;
pub mod qp;
pub mod targets;

pub use follower::FollowerController;
pub use leader::LeaderController;
pub use null::NullController;
pub use swarm_types::config::{self, ControllerConfig};
use swarm_types::messages::{Command, Measurement};

/// One agent's controller. Leaders track the plan, followers run the reach-CBF QP, the null
/// controller answers with zero inputs (the runtime's own cost in benchmarks).
pub trait Controller {
    /// Computes the command answering `measurement` into `command`. Allocation-free, and it
    /// never panics: a step that cannot be computed as the paper says is reported in the
    /// command's diagnostics.
    fn step(&mut self, measurement: &Measurement, command: &mut Command);
}

/// Why a controller could not be built.
#[derive(Debug)]
pub enum ControllerError {
    /// Clarabel refused the QP's fixed structure.
    #[cfg(feature = "clarabel")]
    Solver {
        id: u32,
        source: clarabel::solver::SolverError,
    },
    /// The configuration asks for Clarabel, which this build leaves out (no `clarabel`
    /// feature): only the exact projection is available.
    SolverNotBuilt { id: u32 },
}

impl core::fmt::Display for ControllerError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            #[cfg(feature = "clarabel")]
            ControllerError::Solver { id, .. } => {
                write!(f, "agent {id}: cannot set up the Clarabel QP solver")
            }
            ControllerError::SolverNotBuilt { id } => write!(
                f,
                "agent {id}: controller.qp_solver = \"clarabel\", but this build has no Clarabel \
                 (feature `clarabel`): use \"projection\""
            ),
        }
    }
}

impl core::error::Error for ControllerError {
    fn source(&self) -> Option<&(dyn core::error::Error + 'static)> {
        match self {
            #[cfg(feature = "clarabel")]
            ControllerError::Solver { source, .. } => Some(source),
            ControllerError::SolverNotBuilt { .. } => None,
        }
    }
}

/// The paper's controller for one agent, either role, held by value (no heap).
#[allow(clippy::large_enum_variant)] // by value on purpose: an onboard build has no heap
pub enum FormationController {
    Leader(LeaderController),
    Follower(FollowerController),
}

impl FormationController {
    /// The controller for the agent `config` describes: a leader's tracking or a follower's
    /// reach-CBF QP.
    pub fn new(config: &ControllerConfig) -> Result<Self, ControllerError> {
        Ok(match &config.role {
            config::RoleConfig::Leader(l) => {
                FormationController::Leader(LeaderController::new(config, l))
            }
            config::RoleConfig::Follower(f) => {
                FormationController::Follower(FollowerController::new(config, f)?)
            }
        })
    }
}

impl Controller for FormationController {
    fn step(&mut self, measurement: &Measurement, command: &mut Command) {
        match self {
            FormationController::Leader(c) => c.step(measurement, command),
            FormationController::Follower(c) => c.step(measurement, command),
        }
    }
}

/// The paper's controller for the agent `config` describes, boxed for runtimes that mix it
/// with other [`Controller`]s.
#[cfg(feature = "std")]
pub fn formation_controller(
    config: &ControllerConfig,
) -> Result<Box<dyn Controller>, ControllerError> {
    Ok(Box::new(FormationController::new(config)?))
}
