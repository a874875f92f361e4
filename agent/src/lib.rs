//! The formation controller of the paper, as a pure library: a [`Controller`] takes what an
//! agent receives (a [`Measurement`]) and writes its [`Command`], with no clock, I/O or IPC
//! inside. The agent process, the in-process simulator and the tests all call this code.

pub mod cbf;
pub mod config;
pub mod follower;
pub mod host;
pub mod input_map;
pub mod leader;
pub mod qp;
pub mod targets;

pub use config::ControllerConfig;
use follower::FollowerController;
use leader::LeaderController;
use swarm_model::messages::{Command, Measurement};

/// Why a controller could not be built.
#[derive(Debug, thiserror::Error)]
pub enum ControllerError {
    #[error("agent {id}: cannot set up the Clarabel QP solver: {message}")]
    Solver { id: u32, message: String },
}

/// One agent's controller: leaders track the plan, followers run the reach-CBF QP.
pub enum Controller {
    Leader(LeaderController),
    Follower(Box<FollowerController>),
}

impl Controller {
    pub fn new(config: &ControllerConfig) -> Result<Controller, ControllerError> {
        Ok(match &config.role {
            config::RoleConfig::Leader(l) => Controller::Leader(LeaderController::new(config, l)),
            config::RoleConfig::Follower(f) => {
                Controller::Follower(Box::new(FollowerController::new(config, f)?))
            }
        })
    }

    /// Computes the command answering `measurement`. Allocation-free.
    pub fn step(&mut self, measurement: &Measurement, command: &mut Command) {
        match self {
            Controller::Leader(c) => c.step(measurement, command),
            Controller::Follower(c) => c.step(measurement, command),
        }
    }
}
