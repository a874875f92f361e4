//! Where an agent's controller comes from. Every runtime that steps controllers (an agent
//! process, the in-process simulator, replay, a remote agent process) builds them through a
//! [`ControllerFactory`], so a controller of your own runs under all of them without a change
//! to this project's crates: implement the trait, and hand it to `orchestrator::Runtime` (in
//! process) and to `agent_main` of the `process` module (your own agent binary).

use formation_controller::{formation_controller, Controller, ControllerError, NullController};
use swarm_model::scenario::ConfigError;
use swarm_model::Scenario;

/// Builds the controller of one agent of a validated scenario.
pub trait ControllerFactory {
    /// The controller of the agent at `index` of `scenario.agents`.
    fn build(&self, scenario: &Scenario, index: usize) -> Result<Box<dyn Controller>, BuildError>;
}

/// The paper's controllers: leaders track the plan, followers run the reach-CBF QP.
#[derive(Clone, Copy, Debug, Default)]
pub struct PaperControllers;

impl ControllerFactory for PaperControllers {
    fn build(&self, scenario: &Scenario, index: usize) -> Result<Box<dyn Controller>, BuildError> {
        Ok(formation_controller(&scenario.controller_config(index)?)?)
    }
}

/// Controllers that answer every measurement with a zero input: the runtime's own cost, for
/// benchmarks.
#[derive(Clone, Copy, Debug, Default)]
pub struct NullControllers;

impl ControllerFactory for NullControllers {
    fn build(&self, scenario: &Scenario, index: usize) -> Result<Box<dyn Controller>, BuildError> {
        let id = scenario.controller_config(index)?.id;
        Ok(Box::new(NullController::new(id)))
    }
}

/// Why a controller could not be built.
#[derive(Debug, thiserror::Error)]
pub enum BuildError {
    /// The scenario does not describe this agent's controller.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The paper's controller refused its configuration.
    #[error(transparent)]
    Controller(#[from] ControllerError),
    /// A controller of your own refused to be built; the message says why.
    #[error("agent {id}: {reason}")]
    Refused { id: u32, reason: String },
}
