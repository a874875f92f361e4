//! The in-process simulator: the whole swarm in one process, stepping the same
//! [`TickPipeline`] as the physics process, with the controllers called in place as its
//! [`CommandSource`] and the recorder inline as its sink.

use agent::factory::{BuildError, ControllerFactory, PaperControllers};
use formation_controller::Controller;
use std::path::PathBuf;
use std::time::{Duration, Instant};
use swarm_model::messages::{Command, Measurement};
use swarm_model::Scenario;
use swarm_recording::{CsvError, CsvStream, FlightError, FlightRecorder, Observed, RecordingStats};
use swarm_world::recorder::InlineRecording;
use swarm_world::timeseries::plot_rows;
use swarm_world::{
    CommandSource, FrameSink, Inbox, RunSummary, Settled, Thinned, TickPipeline, TickTiming,
    TimeSeries, World,
};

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
    /// Wall-clock time of the loop.
    pub elapsed: Duration,
    /// How the flight recording went, when there was one.
    pub flight: Option<(RecordingStats, Option<FlightError>)>,
}

/// The recorder inline, and the flight recorder after it on the same frame; with a stream, the
/// rows go to the file every simulated second and only a thinned copy stays.
struct SimSink {
    inline: InlineRecording,
    flight: Option<FlightRecorder>,
    stream: Option<(CsvStream, Thinned)>,
    flush_every: u64,
}

impl SimSink {
    fn flush(&mut self) {
        if let Some(stream) = self.stream.as_mut() {
            append(stream, self.inline.take_rows());
        }
    }
}

/// Rows to the file, and to the thinned copy.
fn append((csv, thinned): &mut (CsvStream, Thinned), rows: Vec<Vec<f64>>) {
    csv.append(&rows);
    rows.into_iter().for_each(|r| thinned.push(r));
}

impl FrameSink for SimSink {
    fn record(&mut self, tick: &Settled<'_>) {
        self.inline.record(tick);
        if let Some(flight) = self.flight.as_mut() {
            let (frame, recorder) = self.inline.last();
            flight.observe(frame, Observed::of(recorder));
        }
        if (tick.world.tick() + 1).is_multiple_of(self.flush_every) {
            self.flush();
        }
    }
}

/// Runs `scenario` to its end. `progress` is called with the fraction done, about every 1 %.
pub fn simulate(
    scenario: &Scenario,
    progress: impl FnMut(f64),
) -> Result<SimulationOutput, BuildError> {
    simulate_recorded(scenario, &PaperControllers, None, None, progress)
}

/// [`simulate`] with the controllers `factory` builds, writing every tick to `flight` as well,
/// and the time series to `csv` as it goes (then [`SimulationOutput::series`] holds only the
/// rows the plots need).
pub fn simulate_recorded(
    scenario: &Scenario,
    factory: &dyn ControllerFactory,
    flight: Option<FlightRecorder>,
    csv: Option<PathBuf>,
    mut progress: impl FnMut(f64),
) -> Result<SimulationOutput, BuildError> {
    let mut source = InProcessControllers::new(scenario, factory)?;
    let mut pipeline = TickPipeline::new(scenario, SAFE_STOP_AFTER);
    let inline = InlineRecording::new(scenario);
    let columns = inline.last().1.columns().to_vec();
    let mut recording = SimSink {
        inline,
        flight,
        stream: csv.map(|path| {
            (
                CsvStream::create(path, &columns),
                Thinned::new(columns.clone(), plot_rows(columns.len())),
            )
        }),
        flush_every: scenario.ticks_per_second(),
    };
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
    let flight = recording.flight.map(FlightRecorder::finish);
    let (summary, series) = recording.inline.finish();
    let (series, csv_error) = match recording.stream {
        // The rows since the last flush, the final state's among them.
        Some(mut stream) => {
            append(&mut stream, series.rows);
            let (csv, thinned) = stream;
            (thinned.into_series(), csv.close())
        }
        None => (series, None),
    };
    Ok(SimulationOutput {
        summary,
        series,
        csv_error,
        elapsed,
        flight,
    })
}
