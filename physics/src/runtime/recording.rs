//! Recording off the hot path: the loop copies each tick into a [`Frame`] taken from a pool
//! and hands it to a recorder thread over a bounded crossbeam channel; the thread runs the
//! same [`Recorder`] as the simulator and gives the frame back. No allocation on the loop's
//! side after start-up. With a CSV path the thread streams the time series to disk every
//! second, so an hours-long run does not grow in memory.

use super::telemetry::{Telemetry, TelemetryConfig};
use crate::recorder::{write_rows, Frame, Recorder, RunSummary, TickTiming, TimeSeries};
use crate::world::World;
use crossbeam::channel::{bounded, Receiver, Sender, TryRecvError};
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::PathBuf;
use std::thread::JoinHandle;
use swarm_model::messages::Command;
use swarm_model::Scenario;

/// Frames in flight: about a quarter second at 1 kHz, so a slow disk or a busy core never
/// stalls the loop.
const POOL: usize = 256;
/// Nice value of the recorder thread.
const RECORDER_NICE: i32 = 10;

pub struct RecordingLink {
    free: Receiver<Frame>,
    full: Option<Sender<Frame>>,
    thread: Option<JoinHandle<(RunSummary, TimeSeries, Option<String>)>>,
    /// Frames the loop could not record because the pool was empty (real-time mode only).
    pub dropped: u64,
}

impl RecordingLink {
    pub fn start(
        scenario: &Scenario,
        telemetry: Option<TelemetryConfig>,
        csv: Option<PathBuf>,
    ) -> Self {
        let n = scenario.agents.len();
        let (free_tx, free_rx) = bounded::<Frame>(POOL);
        let (full_tx, full_rx) = bounded::<Frame>(POOL);
        for _ in 0..POOL {
            free_tx.send(Frame::new(n)).expect("pool has room");
        }
        let mut recorder = Recorder::new(scenario);
        let mut telemetry = telemetry.map(Telemetry::new);
        let flush_every = ((1.0 / scenario.simulation.dt).round() as u64).max(1);
        let thread = std::thread::Builder::new()
            .name("recorder".into())
            .spawn(move || {
                // Below the loop and the agents: recording may lag, they may not.
                // SAFETY: setpriority on the calling thread (who = 0), no pointers.
                unsafe { libc::setpriority(libc::PRIO_PROCESS, 0, RECORDER_NICE) };
                let mut stream = csv.map(|path| CsvStream::create(path, &recorder));
                for frame in full_rx {
                    recorder.observe(&frame);
                    if let Some(t) = telemetry.as_mut() {
                        t.observe(&frame, &recorder);
                    }
                    if let Some(s) = stream.as_mut() {
                        if (frame.tick + 1).is_multiple_of(flush_every) {
                            s.append(recorder.take_rows());
                        }
                    }
                    // The loop may already be gone at the end of the run.
                    let _ = free_tx.send(frame);
                }
                let (summary, mut series) = recorder.finish();
                let csv_error = stream.and_then(|mut s| {
                    s.append(std::mem::take(&mut series.rows));
                    s.close()
                });
                (summary, series, csv_error)
            })
            .expect("spawn the recorder thread");
        RecordingLink {
            free: free_rx,
            full: Some(full_tx),
            thread: Some(thread),
            dropped: 0,
        }
    }

    /// Records the world with this tick's commands (`None`: the final state) and, in the
    /// runtime, the tick's timing with each agent's control-loop latency. With `wait`,
    /// blocks until a frame is free (lockstep must record every tick); without, a full pool
    /// drops the frame and counts it.
    pub fn record(
        &mut self,
        world: &World,
        commands: Option<&[Command]>,
        timing: Option<(&TickTiming, &[u64])>,
        wait: bool,
    ) {
        let frame = if wait {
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
        world.capture(commands, &mut frame);
        if let Some((t, control_loop)) = timing {
            frame.timing.tick_latency_ns = t.tick_latency_ns;
            frame.timing.misses = t.misses;
            frame.timing.control_loop_ns.copy_from_slice(control_loop);
        }
        if let Some(tx) = &self.full {
            let _ = tx.send(frame);
        }
    }

    /// Waits for the recorder and returns the run's summary, its time series (without rows
    /// when they were streamed to a CSV file) and the CSV file's write error, if any.
    pub fn finish(mut self) -> (RunSummary, TimeSeries, Option<String>) {
        drop(self.full.take());
        self.thread
            .take()
            .expect("finish once")
            .join()
            .expect("the recorder thread does not panic")
    }
}

/// `timeseries.csv` written as the run goes.
struct CsvStream {
    writer: Option<BufWriter<File>>,
    error: Option<String>,
    path: PathBuf,
}

impl CsvStream {
    fn create(path: PathBuf, recorder: &Recorder) -> Self {
        let mut s = CsvStream {
            writer: None,
            error: None,
            path,
        };
        match File::create(&s.path) {
            Ok(f) => {
                let mut w = BufWriter::new(f);
                let header = TimeSeries {
                    columns: recorder.columns().to_vec(),
                    rows: Vec::new(),
                };
                if let Err(e) = header.write_header(&mut w) {
                    s.error = Some(e.to_string());
                }
                s.writer = Some(w);
            }
            Err(e) => s.error = Some(e.to_string()),
        }
        s
    }

    fn append(&mut self, rows: Vec<Vec<f64>>) {
        if let Some(w) = self.writer.as_mut() {
            if let Err(e) = write_rows(w, &rows) {
                self.error.get_or_insert(e.to_string());
            }
        }
    }

    /// Flushes; returns the first failure, if any.
    fn close(mut self) -> Option<String> {
        if let Some(mut w) = self.writer.take() {
            if let Err(e) = w.flush() {
                self.error.get_or_insert(e.to_string());
            }
        }
        self.error
            .map(|e| format!("cannot write {}: {e}", self.path.display()))
    }
}
