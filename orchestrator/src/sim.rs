//! The in-process simulator: the whole swarm in one process, stepping the same
//! [`TickPipeline`] as the physics process, with the controllers called in place as its
//! [`CommandSource`] and the recorder inline as its sink.

use formation_controller::{formation_controller, Controller, ControllerConfig, ControllerError};
use std::time::{Duration, Instant};
use swarm_model::messages::{Command, Measurement};
use swarm_model::Scenario;
use swarm_world::recorder::InlineRecording;
use swarm_world::{CommandSource, Inbox, RunSummary, TickPipeline, TickTiming, TimeSeries, World};

/// Misses in a row before the safe stop brakes a robot: the runtime's default. In process every
/// controller answers every tick, so it never engages.
pub const SAFE_STOP_AFTER: u32 = 100;

/// Every agent's controller, called in place: each answers its measurement as it is delivered.
pub struct InProcessControllers {
    controllers: Vec<Box<dyn Controller>>,
    measurement: Measurement,
    commands: Vec<Command>,
}

impl InProcessControllers {
    /// The paper's controller for every agent of `scenario`.
    pub fn new(scenario: &Scenario) -> Result<InProcessControllers, ControllerError> {
        let controllers = (0..scenario.agents.len())
            .map(|i| formation_controller(&ControllerConfig::from_scenario(scenario, i)?))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(InProcessControllers {
            commands: vec![Command::default(); controllers.len()],
            controllers,
            measurement: Measurement::default(),
        })
    }

    /// The commands of the last tick, by agent index.
    pub fn commands(&self) -> &[Command] {
        &self.commands
    }
}

impl CommandSource for InProcessControllers {
    fn deliver(&mut self, world: &World, _release_ns: u64) {
        for (i, controller) in self.controllers.iter_mut().enumerate() {
            world.sense(i, &mut self.measurement);
            controller.step(&self.measurement, &mut self.commands[i]);
        }
    }

    fn collect(&mut self, inbox: &mut Inbox<'_>, _timing: &mut TickTiming) {
        for (i, command) in self.commands.iter().enumerate() {
            inbox.offer(i, command);
        }
    }
}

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
    let mut source = InProcessControllers::new(scenario)?;
    let mut pipeline = TickPipeline::new(scenario, SAFE_STOP_AFTER);
    let mut recording = InlineRecording::new(scenario);
    let steps = scenario.steps();
    let report_every = (steps / 100).max(1);
    let start = Instant::now();
    for step in 0..steps {
        pipeline.tick(&mut source, &mut recording, 0);
        if (step + 1).is_multiple_of(report_every) {
            progress((step + 1) as f64 / steps as f64);
        }
    }
    pipeline.finish(&mut recording);
    let elapsed = start.elapsed();
    let (summary, series) = recording.finish();
    Ok(SimulationOutput {
        summary,
        series,
        elapsed,
    })
}
