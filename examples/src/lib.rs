//! A controller of your own, for the examples: the paper's controller with its input scaled
//! into a disc `|u| <= limit`, a bound that does not depend on the frame (the scenario's
//! `input_bounds` are a box per axis). It is built by [`NormLimitedControllers`], a
//! [`ControllerFactory`], which is all the runtime needs to run it under `sim`, `run` (through
//! the `own_agent` binary) and `replay`.

use agent::factory::{BuildError, ControllerFactory, PaperControllers};
use formation_controller::Controller;
use swarm_model::messages::{Command, Measurement};
use swarm_model::Scenario;

/// The paper's controller, its input scaled into `|u| <= limit`.
pub struct NormLimited {
    inner: Box<dyn Controller>,
    limit: f64,
}

impl Controller for NormLimited {
    fn step(&mut self, measurement: &Measurement, command: &mut Command) {
        self.inner.step(measurement, command);
        let norm = command.input.iter().map(|x| x * x).sum::<f64>().sqrt();
        if norm > self.limit {
            command.input = command.input.map(|x| x * self.limit / norm);
        }
    }
}

/// Builds a [`NormLimited`] paper controller for every agent.
pub struct NormLimitedControllers {
    pub limit: f64,
}

/// The disc the examples use (m/s^2).
pub const EXAMPLE_LIMIT: f64 = 3.0;

impl ControllerFactory for NormLimitedControllers {
    fn build(&self, scenario: &Scenario, index: usize) -> Result<Box<dyn Controller>, BuildError> {
        if !(self.limit.is_finite() && self.limit > 0.0) {
            return Err(BuildError::Refused {
                id: scenario.agents.get(index).map_or(0, |a| a.id),
                reason: format!("limit {} must be finite and > 0", self.limit),
            });
        }
        Ok(Box::new(NormLimited {
            inner: PaperControllers.build(scenario, index)?,
            limit: self.limit,
        }))
    }
}
