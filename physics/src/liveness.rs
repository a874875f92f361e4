//! `.run/liveness.json`: when physics last accepted a command of each agent. The loop keeps the
//! figures in a [`LivenessBoard`] of atomics as it ticks (no lock, no allocation); the recorder
//! thread copies them out every 20 ms and rewrites the file. The board, not the frames, so that
//! a recorder thread running behind (it is low priority, and may lag by up to its frame pool)
//! does not delay what the supervisor sees. The orchestrator's supervisor reads the file to tell
//! a hung agent process (alive, answering nothing) and to time a restarted one's first accepted
//! command.

use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};
use swarm_runtime::files::{read_json, write_json_line, FileError};
use swarm_world::TickTiming;

/// No command accepted yet.
const NEVER: u64 = u64::MAX;

/// The live figures, written by the loop and read by the recorder thread.
#[derive(Debug)]
pub struct LivenessBoard {
    tick: AtomicU64,
    last_tick: Vec<AtomicU64>,
    last_ns: Vec<AtomicU64>,
    silent: Vec<AtomicU64>,
}

impl LivenessBoard {
    pub fn new(agents: usize) -> LivenessBoard {
        let fill = |v: u64| (0..agents).map(|_| AtomicU64::new(v)).collect();
        LivenessBoard {
            tick: AtomicU64::new(0),
            last_tick: fill(NEVER),
            last_ns: fill(0),
            silent: fill(0),
        }
    }

    /// After each tick: who answered (a received time in `timing.accepted_ns`) and who was
    /// silent. A coasted tick asked no one and moves only the tick.
    pub fn record(&self, tick: u64, timing: &TickTiming) {
        self.tick.store(tick, Ordering::Relaxed);
        if timing.coasted {
            return;
        }
        for (a, &ns) in timing.accepted_ns.iter().enumerate() {
            if ns > 0 {
                self.last_tick[a].store(tick, Ordering::Relaxed);
                self.last_ns[a].store(ns, Ordering::Relaxed);
                self.silent[a].store(0, Ordering::Relaxed);
            } else {
                self.silent[a].fetch_add(1, Ordering::Relaxed);
            }
        }
    }

    fn copy_into(&self, state: &mut Liveness) {
        state.tick = self.tick.load(Ordering::Relaxed);
        for a in 0..self.last_tick.len() {
            let t = self.last_tick[a].load(Ordering::Relaxed);
            state.last_accepted_tick[a] = (t != NEVER).then_some(t);
            state.last_accepted_ns[a] = self.last_ns[a].load(Ordering::Relaxed);
            state.silent_ticks[a] = self.silent[a].load(Ordering::Relaxed);
        }
    }
}

/// Raised whenever a field of [`Liveness`] changes meaning or is removed.
pub const LIVENESS_SCHEMA_VERSION: u32 = 1;

/// The file's content.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Liveness {
    pub schema_version: u32,
    /// The last tick recorded.
    pub tick: u64,
    /// Agent ids, by index.
    pub ids: Vec<u32>,
    /// By agent index: the last tick whose command was accepted, if any.
    pub last_accepted_tick: Vec<Option<u64>>,
    /// By agent index: when physics received that command (`CLOCK_MONOTONIC` ns; 0: never).
    pub last_accepted_ns: Vec<u64>,
    /// By agent index: ticks physics served (asked the agent) since then. Ticks physics
    /// coasted through its own stall do not count: they are no agent's silence.
    pub silent_ticks: Vec<u64>,
}

impl Liveness {
    pub fn read(path: &Path) -> Result<Liveness, FileError> {
        read_json(path, "liveness")
    }
}

/// Rewrites the file from the board every `every` of wall time, checked at each frame the
/// recorder thread takes (in lockstep, where a tick may wait 2 s for a silent agent, that is
/// every tick), and at the end.
pub struct LivenessTracker {
    path: PathBuf,
    every: Duration,
    last_write: Option<Instant>,
    board: Arc<LivenessBoard>,
    state: Liveness,
}

impl LivenessTracker {
    pub fn new(
        path: PathBuf,
        ids: Vec<u32>,
        every: Duration,
        board: Arc<LivenessBoard>,
    ) -> LivenessTracker {
        let n = ids.len();
        LivenessTracker {
            path,
            every,
            last_write: None,
            board,
            state: Liveness {
                schema_version: LIVENESS_SCHEMA_VERSION,
                tick: 0,
                ids,
                last_accepted_tick: vec![None; n],
                last_accepted_ns: vec![0; n],
                silent_ticks: vec![0; n],
            },
        }
    }

    /// At each frame (`is_final` for the last).
    pub fn observe(&mut self, is_final: bool) {
        let due = self.last_write.is_none_or(|at| at.elapsed() >= self.every);
        if is_final || due {
            self.board.copy_into(&mut self.state);
            // Best effort: supervision reads the last complete file; a full disk must not stop
            // the run.
            let _ = write_json_line(&self.path, "liveness", &self.state);
            self.last_write = Some(Instant::now());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_board_keeps_the_last_answer_and_counts_served_silence_only() {
        let board = LivenessBoard::new(2);
        let mut timing = TickTiming::new(2);
        timing.accepted_ns = vec![500, 0];
        board.record(7, &timing);
        timing.accepted_ns = vec![0, 0];
        board.record(8, &timing);
        timing.coasted = true;
        board.record(9, &timing);
        let mut state = Liveness {
            last_accepted_tick: vec![None; 2],
            last_accepted_ns: vec![0; 2],
            silent_ticks: vec![0; 2],
            ..Liveness::default()
        };
        board.copy_into(&mut state);
        assert_eq!(state.tick, 9);
        assert_eq!(state.last_accepted_tick, vec![Some(7), None]);
        assert_eq!(state.last_accepted_ns, vec![500, 0]);
        assert_eq!(
            state.silent_ticks,
            vec![1, 2],
            "the coasted tick is no one's silence"
        );
    }
}
