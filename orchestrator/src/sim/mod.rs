//! The in-process simulator: the whole swarm in one process, stepping the same
//! [`TickPipeline`] as the physics process, with the controllers called in place as its
//! [`CommandSource`] and the recording as its sink (`sink.rs`: inline, or on a thread for a
//! large swarm).

use agent::factory::{BuildError, ControllerFactory, PaperControllers};
use formation_controller::Controller;
use std::path::PathBuf;
use std::time::{Duration, Instant};
use swarm_model::messages::{Command, Measurement};
use swarm_model::Scenario;
use swarm_recording::{CsvError, FlightError, FlightRecorder, RecordingStats};
use swarm_world::{CommandSource, Inbox, RunSummary, TickPipeline, TickTiming, TimeSeries, World};

mod sink;
use sink::SimSink;
pub use sink::{RecorderPlacement, THREAD_FROM_AGENTS};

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
    /// The controller `factory` builds for every agent of `scenario`.
    pub fn new(
        scenario: &Scenario,
        factory: &dyn ControllerFactory,
    ) -> Result<InProcessControllers, BuildError> {
        let controllers = (0..scenario.agents.len())
            .map(|i| factory.build(scenario, i))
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
            let command = &mut self.commands[i];
            let sequence = command.sequence + 1;
            controller.step(&self.measurement, command);
            // As an agent process numbers its controller's steps.
            command.sequence = sequence;
        }
    }

    fn collect(&mut self, inbox: &mut Inbox<'_>, _timing: &mut TickTiming) {
        for (i, command) in self.commands.iter().enumerate() {
            inbox.offer(i, command, 0);
        }
    }
}

/// What a simulation produced.
pub struct SimulationOutput {
    pub summary: RunSummary,
    /// Every row; when the series was streamed to a file, the rows [`Thinned`] keeps for the
    /// plots (at most [`plot_rows`], the last included).
    pub series: TimeSeries,
    /// Why the streamed file is incomplete, if it is.
    pub csv_error: Option<CsvError>,
    /// Each row's velocities (agent after agent, the scenario's components), when
    /// [`SimRecording::velocities`] asked for them.
    pub velocities: Vec<Vec<f64>>,
    /// Frames the live view sent, when there was one.
    pub live_frames: Option<u64>,
    /// Wall-clock time of the loop.
    pub elapsed: Duration,
    /// How the flight recording went, when there was one.
    pub flight: Option<(RecordingStats, Option<FlightError>)>,
}

/// Runs `scenario` to its end. `progress` is called with the fraction done, about every 1 %.
pub fn simulate(
    scenario: &Scenario,
    progress: impl FnMut(f64),
) -> Result<SimulationOutput, BuildError> {
    simulate_recorded(
        scenario,
        &PaperControllers,
        SimRecording::default(),
        progress,
    )
}

/// What a simulation records beside its summary and time series, and where.
#[derive(Default)]
pub struct SimRecording {
    /// Every tick to a flight recording as well.
    pub flight: Option<FlightRecorder>,
    /// The time series streamed to this file as the run goes (then
    /// [`SimulationOutput::series`] holds only the rows the plots need).
    pub csv: Option<PathBuf>,
    pub placement: RecorderPlacement,
    /// Keep every agent's velocity at each row of the time series.
    pub velocities: bool,
    /// Serve the run live as it goes.
    pub live: Option<swarm_live::LiveView>,
    /// Simulated seconds per second of wall time (`1.0`: real time); as fast as it goes
    /// without.
    pub pace: Option<f64>,
}

/// [`simulate`] with the controllers `factory` builds, recording as `recording` says.
pub fn simulate_recorded(
    scenario: &Scenario,
    factory: &dyn ControllerFactory,
    recording: SimRecording,
    mut progress: impl FnMut(f64),
) -> Result<SimulationOutput, BuildError> {
    let mut source = InProcessControllers::new(scenario, factory)?;
    let mut pipeline = TickPipeline::new(scenario, SAFE_STOP_AFTER);
    let pace = recording.pace.filter(|p| *p > 0.0 && p.is_finite());
    let mut recording = SimSink::new(scenario, recording);
    let steps = scenario.steps();
    let report_every = (steps / 100).max(1);
    let start = Instant::now();
    for step in 0..steps {
        pipeline.tick(&mut source, &mut recording, 0);
        if let Some(pace) = pace {
            let due =
                start + Duration::from_secs_f64((step + 1) as f64 * scenario.simulation.dt / pace);
            std::thread::sleep(due.saturating_duration_since(Instant::now()));
        }
        if (step + 1).is_multiple_of(report_every) {
            progress((step + 1) as f64 / steps as f64);
        }
    }
    pipeline.finish(&mut recording);
    let recorded = recording.finish();
    Ok(SimulationOutput {
        summary: recorded.summary,
        series: recorded.series,
        velocities: recorded.velocities,
        live_frames: recorded.live_frames,
        csv_error: recorded.csv_error,
        // The loop and, on a thread, the recording's last frames.
        elapsed: start.elapsed(),
        flight: recorded.flight,
    })
}
