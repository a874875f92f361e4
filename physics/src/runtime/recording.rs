//! Recording off the hot path: the loop copies each tick into a [`Frame`] taken from a pool
//! and hands it to a recorder thread over a bounded crossbeam channel; the thread runs the
//! same [`Recorder`] as the simulator and gives the frame back. No allocation on either side
//! after start-up.

use crate::recorder::{Frame, Recorder, RunSummary, TimeSeries};
use crate::world::World;
use crossbeam::channel::{bounded, Receiver, Sender, TryRecvError};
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
    thread: Option<JoinHandle<(RunSummary, TimeSeries)>>,
    /// Frames the loop could not record because the pool was empty (real-time mode only).
    pub dropped: u64,
}

impl RecordingLink {
    pub fn start(scenario: &Scenario) -> Self {
        let n = scenario.agents.len();
        let (free_tx, free_rx) = bounded::<Frame>(POOL);
        let (full_tx, full_rx) = bounded::<Frame>(POOL);
        for _ in 0..POOL {
            free_tx.send(Frame::new(n)).expect("pool has room");
        }
        let mut recorder = Recorder::new(scenario);
        let thread = std::thread::Builder::new()
            .name("recorder".into())
            .spawn(move || {
                // Below the loop and the agents: recording may lag, they may not.
                // SAFETY: setpriority on the calling thread (who = 0), no pointers.
                unsafe { libc::setpriority(libc::PRIO_PROCESS, 0, RECORDER_NICE) };
                for frame in full_rx {
                    recorder.observe(&frame);
                    // The loop may already be gone at the end of the run.
                    let _ = free_tx.send(frame);
                }
                recorder.finish()
            })
            .expect("spawn the recorder thread");
        RecordingLink {
            free: free_rx,
            full: Some(full_tx),
            thread: Some(thread),
            dropped: 0,
        }
    }

    /// Records the world with this tick's commands (`None`: the final state). With `wait`,
    /// blocks until a frame is free (lockstep must record every tick); without, a full pool
    /// drops the frame and counts it.
    pub fn record(&mut self, world: &World, commands: Option<&[Command]>, wait: bool) {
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
        if let Some(tx) = &self.full {
            let _ = tx.send(frame);
        }
    }

    /// Waits for the recorder and returns the run's summary and time series.
    pub fn finish(mut self) -> (RunSummary, TimeSeries) {
        drop(self.full.take());
        self.thread
            .take()
            .expect("finish once")
            .join()
            .expect("the recorder thread does not panic")
    }
}
