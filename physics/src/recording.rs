//! Recording off the hot path: the loop copies each tick into a `Frame` taken from a pool
//! and hands it to a recorder thread over a bounded crossbeam channel; the thread runs the
//! same [`Recorder`] as the simulator and gives the frame back. No allocation on the loop's
//! side after start-up. With a CSV path the thread streams the time series to disk every
//! second, so an hours-long run does not grow in memory; with a flight recorder it writes
//! `recording.mcap` from the same frames.

use crate::liveness::LivenessBoard;
use crate::telemetry::{Telemetry, TelemetryConfig};
use crossbeam::channel::{bounded, Receiver, Sender, TryRecvError};
use std::path::PathBuf;
use std::sync::Arc;
use std::thread::JoinHandle;
use swarm_model::Scenario;
use swarm_recording::{CsvError, CsvStream, FlightError, FlightRecorder, Observed, RecordingStats};
use swarm_world::{Frame, FrameSink, Recorder, RunSummary, Settled, TimeSeries};

/// Frames in flight: about a quarter second at 1 kHz, so a slow disk or a busy core never
/// stalls the loop; fewer when that many would hold more than [`POOL_BYTES`] (a frame of a
/// 10 000-agent swarm is several MB: 256 of them were gigabytes, faulted in page by page on
/// the tick as the frames were first used), but never fewer than [`MIN_POOL`].
const POOL: usize = 256;
const MIN_POOL: usize = 8;
const POOL_BYTES: usize = 64 << 20;

/// How many frames of `frame_bytes` each the pool holds.
fn pool_size(frame_bytes: usize) -> usize {
    (POOL_BYTES / frame_bytes.max(1)).clamp(MIN_POOL, POOL)
}
/// Nice value of the recorder thread.
const RECORDER_NICE: i32 = 10;
/// Rows of the time series written in one `write` (whole rows only, so a file cut short by a
/// crash ends on a row), each a step of progress for the supervisor.
const ROWS_PER_STEP: usize = 10;

/// Why the recording is incomplete or could not start.
#[derive(Debug, thiserror::Error)]
pub enum RecordingError {
    /// The recorder thread could not be started.
    #[error("cannot start the recorder thread")]
    Spawn {
        #[source]
        source: std::io::Error,
    },
    /// The streamed time series could not be created, or stops short.
    #[error(transparent)]
    Csv(#[from] CsvError),
    /// The recorder thread panicked: no summary.
    #[error("the recorder thread panicked: the run's summary is lost")]
    Panicked,
}

/// What the recorder thread hands over at the end.
pub struct Recorded {
    pub summary: RunSummary,
    /// Without rows when they were streamed to a CSV file.
    pub series: TimeSeries,
    /// Why the streamed `timeseries.csv` is incomplete, if it is.
    pub csv_error: Option<RecordingError>,
    /// How the flight recording went, and why it is incomplete, if it is.
    pub flight: Option<(RecordingStats, Option<FlightError>)>,
}

pub struct RecordingLink {
    free: Receiver<Frame>,
    full: Option<Sender<Frame>>,
    thread: Option<JoinHandle<Recorded>>,
    /// Whether a tick waits for a free frame rather than drop it.
    wait: bool,
    /// Frames the loop could not record because the pool was empty (real-time mode only).
    pub dropped: u64,
}

impl RecordingLink {
    /// Starts the recorder thread. With `wait` every tick is recorded (lockstep); without, a tick
    /// finding the pool empty is dropped and counted, so a slow disk never stalls real time.
    pub fn start(
        scenario: &Scenario,
        telemetry: Option<TelemetryConfig>,
        csv: Option<PathBuf>,
        mut flight: Option<FlightRecorder>,
        mut live: Option<swarm_live::LiveView>,
        wait: bool,
        liveness: Arc<LivenessBoard>,
    ) -> Result<Self, RecordingError> {
        let n = scenario.agents.len();
        let offers = flight.is_some();
        let frame = || Frame::for_recording(n, offers);
        let first = frame();
        let pool = pool_size(first.heap_bytes());
        let (free_tx, free_rx) = bounded::<Frame>(pool);
        let (full_tx, full_rx) = bounded::<Frame>(pool);
        // Room for `pool` frames was just made, and the receiver is alive.
        let _ = free_tx.send(first);
        for _ in 1..pool {
            let _ = free_tx.send(frame());
        }
        let mut recorder = Recorder::new(scenario);
        let mut telemetry = telemetry.map(Telemetry::new);
        let flush_every = scenario.ticks_per_second();
        let thread = std::thread::Builder::new()
            .name("recorder".into())
            .spawn(move || {
                // Below the loop and the agents: recording may lag, they may not.
                swarm_runtime::realtime::set_thread_nice(RECORDER_NICE);
                let mut stream = csv.map(|path| CsvStream::create(path, recorder.columns()));
                for frame in full_rx {
                    recorder.observe(&frame);
                    if let Some(f) = flight.as_mut() {
                        f.observe(&frame, Observed::of(&recorder));
                    }
                    if let Some(l) = live.as_mut() {
                        l.observe(&frame, &Observed::of(&recorder));
                    }
                    if let Some(t) = telemetry.as_mut() {
                        t.observe(&frame, &recorder);
                    }
                    if let Some(s) = stream.as_mut() {
                        if (frame.tick + 1).is_multiple_of(flush_every) {
                            // A second of a large swarm's rows is seconds of formatting on a
                            // busy machine: each chunk written is progress the supervisor sees.
                            for rows in recorder.take_rows().chunks(ROWS_PER_STEP) {
                                s.append(rows);
                                liveness.advance();
                            }
                        }
                    }
                    liveness.advance();
                    // The loop may already be gone at the end of the run.
                    let _ = free_tx.send(frame);
                }
                let flight = flight.map(FlightRecorder::finish);
                if let Some(l) = live {
                    l.stop();
                }
                let (summary, mut series) = recorder.finish();
                let csv_error = stream.and_then(|mut s| {
                    s.append(&std::mem::take(&mut series.rows));
                    s.close().map(RecordingError::from)
                });
                Recorded {
                    summary,
                    series,
                    csv_error,
                    flight,
                }
            })
            .map_err(|source| RecordingError::Spawn { source })?;
        Ok(RecordingLink {
            free: free_rx,
            full: Some(full_tx),
            thread: Some(thread),
            wait,
            dropped: 0,
        })
    }

    /// Waits for the recorder and returns what it recorded.
    pub fn finish(mut self) -> Result<Recorded, RecordingError> {
        drop(self.full.take());
        match self.thread.take() {
            Some(thread) => thread.join().map_err(|_| RecordingError::Panicked),
            None => Err(RecordingError::Panicked),
        }
    }
}

impl FrameSink for RecordingLink {
    /// Copies the tick into a frame from the pool and hands it to the recorder thread. The final
    /// state always waits for a frame.
    fn record(&mut self, tick: &Settled<'_>) {
        let frame = if self.wait || tick.is_final {
            self.free.recv().ok()
        } else {
            match self.free.try_recv() {
                Ok(f) => Some(f),
                Err(TryRecvError::Empty) | Err(TryRecvError::Disconnected) => None,
            }
        };
        let Some(mut frame) = frame else {
            self.dropped += 1;
            return;
        };
        frame.capture(tick);
        if let Some(tx) = &self.full {
            let _ = tx.send(frame);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_pool_holds_a_quarter_second_of_small_frames_and_a_bounded_size_of_large_ones() {
        assert_eq!(pool_size(Frame::new(8).heap_bytes()), POOL);
        let large = Frame::new(10_000).heap_bytes();
        let pool = pool_size(large);
        assert!(
            (MIN_POOL..POOL).contains(&pool),
            "{pool} frames of {large} B"
        );
        assert!(pool == MIN_POOL || pool * large <= POOL_BYTES);
    }
}
