//! Where `sim` records. The recorder (time series, run summary, rigidity monitor), the flight
//! recorder and the streamed CSV see every frame in tick order, either on the loop's thread or,
//! for a large swarm on a machine with a core to spare, on a thread of their own fed through a
//! small pool of frames, as the physics process records. Both see the same frames in the same
//! order, so the outputs are the same bit for bit; the thread only lets the recording (above
//! all the rigidity monitor, whose factorization grows faster than the swarm) run beside the
//! loop instead of after each tick.

use super::SimRecording;
use crossbeam::channel::{bounded, Receiver, Sender};
use std::thread::JoinHandle;
use swarm_live::LiveView;
use swarm_model::Scenario;
use swarm_recording::{CsvError, CsvStream, FlightError, FlightRecorder, Observed, RecordingStats};
use swarm_world::timeseries::plot_rows;
use swarm_world::{Frame, FrameSink, Recorder, RunSummary, Settled, Thinned, TimeSeries};

/// Where the recording runs.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum RecorderPlacement {
    /// On its own thread from [`THREAD_FROM_AGENTS`] agents when the machine has two cores or
    /// more, on the loop's thread otherwise.
    #[default]
    Auto,
    /// On the loop's thread, after each tick.
    Inline,
    /// On a thread of its own.
    Thread,
}

/// The swarm size from which [`RecorderPlacement::Auto`] records on a thread. Below it a tick is
/// so short that handing its frame over costs about what recording it does (`sim`, 2 cores:
/// case (iii), 8 agents, 1.05x slower on a thread; generated swarms of 16, 32, 64 and 128 agents
/// 1.1x, 1.2x, 1.5x and 1.75x faster).
pub const THREAD_FROM_AGENTS: usize = 16;

/// Frames in flight between the loop and the recorder thread, fewer when that many would hold
/// more than [`POOL_BYTES`].
const POOL: usize = 16;
const POOL_BYTES: usize = 64 << 20;

impl RecorderPlacement {
    fn threaded(self, agents: usize) -> bool {
        match self {
            RecorderPlacement::Inline => false,
            RecorderPlacement::Thread => true,
            RecorderPlacement::Auto => {
                agents >= THREAD_FROM_AGENTS
                    && std::thread::available_parallelism().is_ok_and(|n| n.get() >= 2)
            }
        }
    }
}

/// What the recording produced.
pub(super) struct Recorded {
    pub summary: RunSummary,
    pub series: TimeSeries,
    pub velocities: Vec<Vec<f64>>,
    /// Frames the live view sent, when there was one.
    pub live_frames: Option<u64>,
    pub csv_error: Option<CsvError>,
    pub flight: Option<(RecordingStats, Option<FlightError>)>,
}

/// The recorder, and the flight recorder after it on the same frame; with a stream, the rows go
/// to the file every simulated second and only a thinned copy stays.
struct Recording {
    recorder: Recorder,
    flight: Option<FlightRecorder>,
    live: Option<LiveView>,
    stream: Option<(CsvStream, Thinned)>,
    flush_every: u64,
}

impl Recording {
    /// Whether it reads the offers of a frame: only the flight recording logs them.
    fn logs_offers(&self) -> bool {
        self.flight.is_some()
    }

    /// What `recording` asks for, but where it runs and at what pace (the loop's matters).
    fn new(scenario: &Scenario, recording: SimRecording) -> Self {
        let SimRecording {
            flight,
            csv,
            velocities,
            live,
            placement: _,
            pace: _,
        } = recording;
        let recorder = Recorder::new(scenario);
        let recorder = if velocities {
            recorder.keeping_velocities()
        } else {
            recorder
        };
        let columns = recorder.columns().to_vec();
        let stream = csv.map(|path| {
            let thinned = Thinned::new(columns.clone(), plot_rows(columns.len()));
            (CsvStream::create(path, &columns), thinned)
        });
        Recording {
            recorder,
            flight,
            live,
            stream,
            flush_every: scenario.ticks_per_second(),
        }
    }

    fn observe(&mut self, frame: &Frame) {
        self.recorder.observe(frame);
        if let Some(flight) = self.flight.as_mut() {
            flight.observe(frame, Observed::of(&self.recorder));
        }
        if let Some(live) = self.live.as_mut() {
            live.observe(frame, &Observed::of(&self.recorder));
        }
        if (frame.tick + 1).is_multiple_of(self.flush_every) {
            if let Some(stream) = self.stream.as_mut() {
                append(stream, self.recorder.take_rows());
            }
        }
    }

    fn finish(mut self) -> Recorded {
        let flight = self.flight.map(FlightRecorder::finish);
        let live_frames = self.live.map(|live| {
            let sent = live.frames_sent;
            live.stop();
            sent
        });
        let velocities = self.recorder.take_velocity_rows();
        let (summary, series) = self.recorder.finish();
        let (series, csv_error) = match self.stream {
            // The rows since the last flush, the final state's among them.
            Some(mut stream) => {
                append(&mut stream, series.rows);
                let (csv, thinned) = stream;
                (thinned.into_series(), csv.close())
            }
            None => (series, None),
        };
        Recorded {
            summary,
            series,
            velocities,
            live_frames,
            csv_error,
            flight,
        }
    }
}

/// Rows to the file, and to the thinned copy.
fn append((csv, thinned): &mut (CsvStream, Thinned), rows: Vec<Vec<f64>>) {
    csv.append(&rows);
    rows.into_iter().for_each(|r| thinned.push(r));
}

/// The recording on its thread: frames go full to it and come back free.
struct RecorderThread {
    free: Receiver<Frame>,
    full: Option<Sender<Frame>>,
    thread: JoinHandle<Option<Recorded>>,
}

impl RecorderThread {
    /// The thread, or the recording back when the system refuses a thread.
    fn start(agents: usize, recording: Box<Recording>) -> Result<RecorderThread, Box<Recording>> {
        let offers = recording.logs_offers();
        let frame = move || Frame::for_recording(agents, offers);
        let first = frame();
        let pool = (POOL_BYTES / first.heap_bytes().max(1)).clamp(2, POOL);
        let (free_tx, free_rx) = bounded::<Frame>(pool);
        let (full_tx, full_rx) = bounded::<Frame>(pool);
        // The recording crosses only once the thread exists, so a refusal leaves it here.
        let (handover_tx, handover_rx) = bounded::<Box<Recording>>(1);
        let returns = free_tx.clone();
        let spawned = std::thread::Builder::new()
            .name("recorder".into())
            .spawn(move || {
                let mut recording = handover_rx.recv().ok()?;
                for frame in full_rx {
                    recording.observe(&frame);
                    // The loop may already be gone at the end of the run.
                    let _ = returns.send(frame);
                }
                Some(recording.finish())
            });
        let Ok(thread) = spawned else {
            return Err(recording);
        };
        // The thread holds its receiver until it has taken the recording, and room for `pool`
        // frames was just made.
        let _ = handover_tx.send(recording);
        let _ = free_tx.send(first);
        for _ in 1..pool {
            let _ = free_tx.send(frame());
        }
        Ok(RecorderThread {
            free: free_rx,
            full: Some(full_tx),
            thread,
        })
    }
}

/// `sim`'s [`FrameSink`]: every tick recorded, in order, wherever the recording runs.
pub(super) struct SimSink(Placed);

enum Placed {
    Inline {
        frame: Box<Frame>,
        recording: Box<Recording>,
    },
    Thread(RecorderThread),
}

impl SimSink {
    pub fn new(scenario: &Scenario, recording: SimRecording) -> SimSink {
        let agents = scenario.agents.len();
        let placement = recording.placement;
        let recording = Box::new(Recording::new(scenario, recording));
        // Without a thread (the system refused one) the recording runs inline.
        let recording = if placement.threaded(agents) {
            match RecorderThread::start(agents, recording) {
                Ok(thread) => return SimSink(Placed::Thread(thread)),
                Err(recording) => recording,
            }
        } else {
            recording
        };
        SimSink(Placed::Inline {
            frame: Box::new(Frame::for_recording(agents, recording.logs_offers())),
            recording,
        })
    }

    /// Waits for the recording to see the last frame; a panic of the recorder thread goes on
    /// here, as it would have inline.
    pub fn finish(self) -> Recorded {
        match self.0 {
            Placed::Inline { recording, .. } => recording.finish(),
            Placed::Thread(mut t) => {
                drop(t.full.take());
                let recorded = t
                    .thread
                    .join()
                    .unwrap_or_else(|panic| std::panic::resume_unwind(panic));
                // The thread took the recording before it was handed a frame.
                recorded.unwrap_or_else(|| unreachable!("the recording was handed over"))
            }
        }
    }
}

impl FrameSink for SimSink {
    fn record(&mut self, tick: &Settled<'_>) {
        match &mut self.0 {
            Placed::Inline { frame, recording } => {
                frame.capture(tick);
                recording.observe(frame);
            }
            Placed::Thread(t) => {
                // Only a recorder thread that panicked returns no frame; `finish` reports it.
                let Ok(mut frame) = t.free.recv() else { return };
                frame.capture(tick);
                if let Some(full) = &t.full {
                    let _ = full.send(frame);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::generate::{generate, SwarmSpec};
    use crate::sim::{simulate_recorded, SimRecording};
    use agent::factory::PaperControllers;
    use swarm_model::{Dimension, DEFAULT_SCENARIO};

    /// `placement`'s summary, every row, and the streamed file's bytes.
    fn recorded(scenario: &Scenario, placement: RecorderPlacement) -> (RunSummary, String) {
        let path = std::env::temp_dir().join(format!(
            "sim-sink-{}-{}-{placement:?}.csv",
            std::process::id(),
            scenario.agents.len()
        ));
        let recording = SimRecording {
            flight: None,
            csv: Some(path.clone()),
            placement,
            ..SimRecording::default()
        };
        let out = simulate_recorded(scenario, &PaperControllers, recording, |_| {}).unwrap();
        assert!(out.csv_error.is_none());
        let csv = std::fs::read_to_string(&path).unwrap();
        let _ = std::fs::remove_file(&path);
        (out.summary, csv)
    }

    #[test]
    fn a_recorder_thread_records_what_the_inline_recorder_does_bit_for_bit() {
        let spec = SwarmSpec {
            agents: 40,
            leaders: 3,
            seed: 4,
            duration: 2.0,
            solver: "projection".into(),
            dimension: Dimension::Space,
            safety: false,
            obstacles: 0,
        };
        let swarm = generate(&spec).unwrap();
        for text in [DEFAULT_SCENARIO, swarm.as_str()] {
            let scenario = Scenario::from_toml(text, "t").unwrap();
            let (inline_summary, inline_csv) = recorded(&scenario, RecorderPlacement::Inline);
            let (thread_summary, thread_csv) = recorded(&scenario, RecorderPlacement::Thread);
            assert_eq!(inline_summary, thread_summary);
            assert_eq!(inline_csv, thread_csv);
            assert!(inline_csv.lines().count() > 100);
        }
    }

    /// The monitor every fifth row: those rows measure what every row's monitor measures there,
    /// the others hold the last evaluation, and nothing else in the run changes.
    #[test]
    fn a_longer_rigidity_period_measures_on_its_rows_and_holds_between() {
        let every_row = Scenario::from_toml(DEFAULT_SCENARIO, "t").unwrap();
        let text = DEFAULT_SCENARIO.replace(
            "record_period = 0.01",
            "record_period = 0.01\nrigidity_period = 0.05",
        );
        let sparse = Scenario::from_toml(&text, "t").unwrap();
        assert_eq!(
            (every_row.rigidity_every(), sparse.rigidity_every()),
            (10, 50)
        );
        let a = crate::sim::simulate(&every_row, |_| {}).unwrap();
        let b = crate::sim::simulate(&sparse, |_| {}).unwrap();
        let column = |name| a.series.column(name).unwrap();
        let (det, lambda) = (column("log10_det_bff"), column("lambda_min_bff"));
        assert_eq!(a.series.rows.len(), b.series.rows.len());
        let mut held = 0;
        for (k, (ra, rb)) in a.series.rows.iter().zip(&b.series.rows).enumerate() {
            for c in (0..ra.len()).filter(|&c| c != det && c != lambda) {
                assert_eq!(ra[c].to_bits(), rb[c].to_bits(), "row {k} column {c}");
            }
            if k % 5 == 0 || k + 1 == a.series.rows.len() {
                assert!((ra[det] - rb[det]).abs() <= 1e-9, "row {k}");
                assert!(
                    (ra[lambda] - rb[lambda]).abs() <= 1e-6 * ra[lambda],
                    "row {k}"
                );
            } else {
                let before = &b.series.rows[k - 1];
                held += usize::from(rb[det] == before[det] && rb[lambda] == before[lambda]);
            }
        }
        let between = a.series.rows.len() * 4 / 5;
        assert!(held * 10 >= between * 9, "{held} of {between} rows held");
        assert!(b.summary.min_log10_det_bff >= a.summary.min_log10_det_bff - 1e-9);
        assert_eq!(
            a.summary.rigidity_lost_intervals,
            b.summary.rigidity_lost_intervals
        );
    }

    #[test]
    fn auto_records_inline_below_the_threshold() {
        assert!(!RecorderPlacement::Auto.threaded(THREAD_FROM_AGENTS - 1));
        assert!(!RecorderPlacement::Inline.threaded(10_000));
        assert!(RecorderPlacement::Thread.threaded(3));
    }
}
