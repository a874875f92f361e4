//! The in-process simulator: the whole swarm in one loop, each tick sensing, every
//! controller's step, recording, then one integration step. It calls the same controller and
//! world code as the multi-process runtime.

use agent::{Controller, ControllerConfig, ControllerError};
use physics::{Frame, Recorder, RunSummary, TimeSeries, World};
use std::time::{Duration, Instant};
use swarm_model::messages::{Command, Measurement};
use swarm_model::{Scenario, Vec2};

/// What a simulation produced.
pub struct SimulationOutput {
    pub summary: RunSummary,
    pub series: TimeSeries,
    /// Wall-clock time of the loop.
    pub elapsed: Duration,
}

/// Runs `scenario` to its end. `progress` is called with the fraction done, about every 1 %.
pub fn simulate(
    scenario: &Scenario,
    mut progress: impl FnMut(f64),
) -> Result<SimulationOutput, ControllerError> {
    let n = scenario.agents.len();
    let mut controllers = (0..n)
        .map(|i| Controller::new(&ControllerConfig::from_scenario(scenario, i)))
        .collect::<Result<Vec<_>, _>>()?;
    let mut world = World::new(scenario);
    let mut recorder = Recorder::new(scenario);
    let mut measurement = Measurement::default();
    let mut commands = vec![Command::default(); n];
    let mut inputs = vec![Vec2::zeros(); n];
    let mut frame = Frame::new(n);
    let steps = scenario.steps();
    let report_every = (steps / 100).max(1);
    let start = Instant::now();
    for step in 0..steps {
        for i in 0..n {
            world.sense(i, &mut measurement);
            controllers[i].step(&measurement, &mut commands[i]);
            inputs[i] = Vec2::from(commands[i].input);
        }
        world.capture(Some(&commands), &mut frame);
        recorder.observe(&frame);
        world.step(&inputs);
        if (step + 1).is_multiple_of(report_every) {
            progress((step + 1) as f64 / steps as f64);
        }
    }
    world.capture(None, &mut frame);
    recorder.observe(&frame);
    let elapsed = start.elapsed();
    let (summary, series) = recorder.finish();
    Ok(SimulationOutput {
        summary,
        series,
        elapsed,
    })
}
