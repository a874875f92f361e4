//! `.run/liveness.json`: when physics last accepted a command of each agent, rewritten every few
//! ticks by the recorder thread from the frames it already receives. The orchestrator's
//! supervisor reads it to tell a hung agent process (alive, answering nothing) and to time a
//! restarted one's first accepted command.

use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};
use swarm_runtime::files::{read_json, write_json_line, FileError};
use swarm_world::Frame;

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

/// Follows the frames and rewrites the file every `every` of wall time (and at the end): in
/// lockstep, where a tick may wait 2 s for a silent agent, that is every tick.
pub struct LivenessTracker {
    path: PathBuf,
    every: Duration,
    last_write: Option<Instant>,
    state: Liveness,
}

impl LivenessTracker {
    pub fn new(path: PathBuf, ids: Vec<u32>, every: Duration) -> LivenessTracker {
        let n = ids.len();
        LivenessTracker {
            path,
            every,
            last_write: None,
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

    pub fn observe(&mut self, frame: &Frame) {
        let s = &mut self.state;
        s.tick = frame.tick;
        if !frame.is_final && !frame.timing.coasted {
            for (a, &ns) in frame.timing.accepted_ns.iter().enumerate() {
                if ns > 0 {
                    s.last_accepted_tick[a] = Some(frame.tick);
                    s.last_accepted_ns[a] = ns;
                    s.silent_ticks[a] = 0;
                } else {
                    s.silent_ticks[a] += 1;
                }
            }
        }
        let due = self.last_write.is_none_or(|at| at.elapsed() >= self.every);
        if frame.is_final || due {
            // Best effort: supervision reads the last complete file; a full disk must not stop
            // the run.
            let _ = write_json_line(&self.path, "liveness", &self.state);
            self.last_write = Some(Instant::now());
        }
    }
}
