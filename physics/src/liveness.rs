//! `.run/liveness.bin`: when physics last accepted a command of each agent. The loop keeps the
//! figures in a [`LivenessBoard`] of atomics as it ticks (no lock, no allocation); a thread of
//! its own copies them out every `--liveness-every-ms` (the orchestrator passes a quarter of its
//! hang threshold) and rewrites the file. The board, not the frames, and not
//! the recorder thread: that one is low priority and may spend seconds on one frame of a large
//! swarm (a time-series flush, the rigidity monitor) while the machine is busy, and a file it
//! failed to rewrite would read as a hung physics to the supervisor. The orchestrator's
//! supervisor reads the file to tell a hung agent process (alive, answering nothing) and to time
//! a restarted one's first accepted command.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Duration;
use swarm_runtime::files::write_atomically;
use swarm_world::TickTiming;

/// No command accepted yet.
const NEVER: u64 = u64::MAX;

/// The live figures, written by the loop and read by the recorder thread.
#[derive(Debug)]
pub struct LivenessBoard {
    tick: AtomicU64,
    work: AtomicU64,
    last_tick: Vec<AtomicU64>,
    last_ns: Vec<AtomicU64>,
    heard_ns: Vec<AtomicU64>,
    since_ns: Vec<AtomicU64>,
    since_tick: Vec<AtomicU64>,
    silent: Vec<AtomicU64>,
    missed: Vec<AtomicBool>,
}

impl LivenessBoard {
    pub fn new(agents: usize) -> LivenessBoard {
        let fill = |v: u64| (0..agents).map(|_| AtomicU64::new(v)).collect();
        LivenessBoard {
            tick: AtomicU64::new(0),
            work: AtomicU64::new(0),
            last_tick: fill(NEVER),
            last_ns: fill(0),
            heard_ns: fill(0),
            since_ns: fill(0),
            since_tick: fill(0),
            silent: fill(0),
            missed: (0..agents).map(|_| AtomicBool::new(false)).collect(),
        }
    }

    /// After each tick: who answered (a received time in `timing.accepted_ns`), who answered
    /// late (`timing.late_ns`: alive, so not silent, but no answer that counts) and who was
    /// silent. A coasted tick asked no one and moves only the tick.
    pub fn record(&self, tick: u64, timing: &TickTiming) {
        self.tick.store(tick, Ordering::Relaxed);
        if timing.coasted {
            return;
        }
        for (a, &ns) in timing.accepted_ns.iter().enumerate() {
            if ns > 0 {
                let resumed = self.missed[a].load(Ordering::Relaxed)
                    || self.last_tick[a].load(Ordering::Relaxed) == NEVER;
                if resumed {
                    self.since_ns[a].store(ns, Ordering::Relaxed);
                    self.since_tick[a].store(tick, Ordering::Relaxed);
                }
                self.last_tick[a].store(tick, Ordering::Relaxed);
                self.last_ns[a].store(ns, Ordering::Relaxed);
                self.heard_ns[a].store(ns, Ordering::Relaxed);
                self.silent[a].store(0, Ordering::Relaxed);
                self.missed[a].store(false, Ordering::Relaxed);
                continue;
            }
            // Either way the tick was missed, which ends the run of answers; a late answer
            // (a slow link, a starved process) still shows the process alive: no silence.
            self.missed[a].store(true, Ordering::Relaxed);
            if timing.late_ns[a] > 0 {
                self.heard_ns[a].store(timing.late_ns[a], Ordering::Relaxed);
                self.silent[a].store(0, Ordering::Relaxed);
            } else {
                self.silent[a].fetch_add(1, Ordering::Relaxed);
            }
        }
    }

    /// One step of physics's own work besides a tick: a frame recorded, a stage of finishing.
    pub fn advance(&self) {
        self.work.fetch_add(1, Ordering::Relaxed);
    }

    fn copy_into(&self, state: &mut Liveness) {
        state.tick = self.tick.load(Ordering::Relaxed);
        state.work = self.work.load(Ordering::Relaxed);
        for a in 0..self.last_tick.len() {
            let t = self.last_tick[a].load(Ordering::Relaxed);
            state.last_accepted_tick[a] = (t != NEVER).then_some(t);
            state.last_accepted_ns[a] = self.last_ns[a].load(Ordering::Relaxed);
            state.answering_since_ns[a] = self.since_ns[a].load(Ordering::Relaxed);
            state.answering_since_tick[a] = self.since_tick[a].load(Ordering::Relaxed);
            state.silent_ticks[a] = self.silent[a].load(Ordering::Relaxed);
            state.last_heard_ns[a] = self.heard_ns[a].load(Ordering::Relaxed);
        }
    }
}

/// Raised whenever a field of [`Liveness`] changes meaning or is removed.
pub const LIVENESS_SCHEMA_VERSION: u32 = 4;

/// The file's content.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Liveness {
    pub schema_version: u32,
    /// The last tick recorded.
    pub tick: u64,
    /// Steps of physics's own work besides ticks (frames recorded, stages of finishing): a
    /// physics whose tick stands still while this moves is busy, draining its recorder at the
    /// end of a large run, not hung.
    pub work: u64,
    /// Agent ids, by index.
    pub ids: Vec<u32>,
    /// By agent index: the last tick whose command was accepted, if any.
    pub last_accepted_tick: Vec<Option<u64>>,
    /// By agent index: when physics received that command (`CLOCK_MONOTONIC` ns; 0: never).
    pub last_accepted_ns: Vec<u64>,
    /// By agent index: when physics received the first command of the agent's current run of
    /// answered ticks (one served tick without its command ends a run; a coasted one does not):
    /// a restarted process's first accepted command, exact however late the file is read.
    pub answering_since_ns: Vec<u64>,
    /// By agent index: the tick of that command.
    pub answering_since_tick: Vec<u64>,
    /// By agent index: ticks physics served (asked the agent) since it last heard from it, an
    /// accepted or a late command. Ticks physics coasted through its own stall do not count:
    /// they are no agent's silence.
    pub silent_ticks: Vec<u64>,
    /// By agent index: when physics last received a command of it, accepted or late
    /// (`CLOCK_MONOTONIC` ns; 0: never).
    pub last_heard_ns: Vec<u64>,
}

impl Liveness {
    /// The state before any tick, for the agents `ids`.
    pub fn for_agents(ids: Vec<u32>) -> Liveness {
        let n = ids.len();
        Liveness {
            schema_version: LIVENESS_SCHEMA_VERSION,
            tick: 0,
            work: 0,
            ids,
            last_accepted_tick: vec![None; n],
            last_accepted_ns: vec![0; n],
            answering_since_ns: vec![0; n],
            answering_since_tick: vec![0; n],
            silent_ticks: vec![0; n],
            last_heard_ns: vec![0; n],
        }
    }

    pub fn read(path: &Path) -> Result<Liveness, LivenessError> {
        let bytes = std::fs::read(path).map_err(|source| LivenessError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Liveness::decode(&bytes).map_err(|reason| LivenessError::Format {
            path: path.to_path_buf(),
            reason,
        })
    }

    /// The file's bytes, into `out` (cleared first): [`LIVENESS_MAGIC`], the schema version and
    /// the agent count as two `u32`, `tick` and `work`, then one column per field of eight
    /// bytes per agent (ids widened, a tick never accepted as `u64::MAX`), all little-endian.
    /// A fixed layout a reader takes in with one read and no parsing: as JSON, at 4 096 agents,
    /// writing and parsing it 200 times a second took a tenth of the machine.
    pub fn encode(&self, out: &mut Vec<u8>) {
        out.clear();
        out.extend_from_slice(LIVENESS_MAGIC);
        out.extend_from_slice(&self.schema_version.to_le_bytes());
        out.extend_from_slice(&(self.ids.len() as u32).to_le_bytes());
        for word in [self.tick, self.work] {
            out.extend_from_slice(&word.to_le_bytes());
        }
        let mut column = |values: &mut dyn Iterator<Item = u64>| {
            for v in values {
                out.extend_from_slice(&v.to_le_bytes());
            }
        };
        column(&mut self.ids.iter().map(|&id| u64::from(id)));
        column(&mut self.last_accepted_tick.iter().map(|t| t.unwrap_or(NEVER)));
        for field in [
            &self.last_accepted_ns,
            &self.answering_since_ns,
            &self.answering_since_tick,
            &self.silent_ticks,
            &self.last_heard_ns,
        ] {
            column(&mut field.iter().copied());
        }
    }

    /// The state [`Liveness::encode`] wrote, or what is wrong with `bytes`.
    pub fn decode(bytes: &[u8]) -> Result<Liveness, String> {
        let header = LIVENESS_MAGIC.len() + 8 + 16;
        if bytes.len() < header || &bytes[..LIVENESS_MAGIC.len()] != LIVENESS_MAGIC {
            return Err("not a liveness file (no magic number)".into());
        }
        let u32_at = |k: usize| u32::from_le_bytes(bytes[k..k + 4].try_into().unwrap_or_default());
        let u64_at = |k: usize| u64::from_le_bytes(bytes[k..k + 8].try_into().unwrap_or_default());
        let m = LIVENESS_MAGIC.len();
        let (schema, n) = (u32_at(m), u32_at(m + 4) as usize);
        if schema != LIVENESS_SCHEMA_VERSION {
            return Err(format!(
                "schema version {schema}, this build reads {LIVENESS_SCHEMA_VERSION}"
            ));
        }
        let expected = header + LIVENESS_COLUMNS * 8 * n;
        if bytes.len() != expected {
            return Err(format!(
                "{} bytes for {n} agents, which take {expected}",
                bytes.len()
            ));
        }
        let column =
            |c: usize| -> Vec<u64> { (0..n).map(|a| u64_at(header + 8 * (c * n + a))).collect() };
        Ok(Liveness {
            schema_version: schema,
            tick: u64_at(m + 8),
            work: u64_at(m + 16),
            ids: column(0).into_iter().map(|id| id as u32).collect(),
            last_accepted_tick: column(1)
                .into_iter()
                .map(|t| (t != NEVER).then_some(t))
                .collect(),
            last_accepted_ns: column(2),
            answering_since_ns: column(3),
            answering_since_tick: column(4),
            silent_ticks: column(5),
            last_heard_ns: column(6),
        })
    }
}

/// The first bytes of the liveness file.
pub const LIVENESS_MAGIC: &[u8; 8] = b"SWLIVE\0\0";

/// The per-agent columns of the file: ids, then the six figures.
const LIVENESS_COLUMNS: usize = 7;

/// The liveness file in the run's status folder.
pub const LIVENESS_FILE: &str = "liveness.bin";

/// The liveness file could not be read.
#[derive(Debug, thiserror::Error)]
pub enum LivenessError {
    #[error("cannot read {}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{}: {reason}", path.display())]
    Format { path: PathBuf, reason: String },
}

/// The liveness file for a reader that looks more often than it is written (the supervisor,
/// every 5 ms; physics rewrites it every 20 ms): parsed only when physics has renamed a new one
/// over it, which at a thousand agents is most of what supervision costs.
#[derive(Debug, Default)]
pub struct LivenessReader {
    /// The inode and modification time of the file last parsed: a rename puts a new inode in
    /// place, one that cannot be the current one's.
    version: Option<(u64, i64, i64)>,
    /// Shared with the caller, who reads it every poll: the state is copied only when new.
    last: Option<Arc<Liveness>>,
}

impl LivenessReader {
    /// The file's latest complete state, or `None` while there is no readable one.
    pub fn read(&mut self, path: &Path) -> Option<Arc<Liveness>> {
        use std::os::unix::fs::MetadataExt;
        let Ok(meta) = std::fs::metadata(path) else {
            self.version = None;
            self.last = None;
            return None;
        };
        let version = Some((meta.ino(), meta.mtime(), meta.mtime_nsec()));
        if version != self.version || self.last.is_none() {
            self.last = Liveness::read(path).ok().map(Arc::new);
            self.version = version;
        }
        self.last.clone()
    }
}

/// Where the liveness file goes and how often it is rewritten.
#[derive(Clone, Debug)]
pub struct LivenessConfig {
    pub path: PathBuf,
    pub every: Duration,
}

/// Rewrites the file from the board every `every` of wall time, on its own thread
/// ([`LivenessTracker::spawn`]), and once more at the end.
pub struct LivenessTracker {
    config: LivenessConfig,
    board: Arc<LivenessBoard>,
    state: Liveness,
    /// The encoded state, reused from one write to the next.
    bytes: Vec<u8>,
}

impl LivenessTracker {
    pub fn new(
        config: LivenessConfig,
        ids: Vec<u32>,
        board: Arc<LivenessBoard>,
    ) -> LivenessTracker {
        LivenessTracker {
            config,
            board,
            state: Liveness::for_agents(ids),
            bytes: Vec::new(),
        }
    }

    fn write(&mut self) {
        self.board.copy_into(&mut self.state);
        self.state.encode(&mut self.bytes);
        // Best effort: supervision reads the last complete file; a full disk must not stop the
        // run.
        let _ = write_atomically(&self.config.path, &self.bytes);
    }

    /// Starts the thread that rewrites the file every `every` until [`LivenessWriter::finish`].
    /// It inherits the caller's scheduling: start it before the real-time settings.
    pub fn spawn(mut self) -> std::io::Result<LivenessWriter> {
        let stop = Arc::new(AtomicBool::new(false));
        let stopping = stop.clone();
        let thread = std::thread::Builder::new()
            .name("liveness".into())
            .spawn(move || loop {
                // Read before writing: a stop that comes after still gets one more write.
                let last = stopping.load(Ordering::Acquire);
                self.write();
                if last {
                    return;
                }
                std::thread::park_timeout(self.config.every);
            })?;
        Ok(LivenessWriter {
            stop,
            thread: Some(thread),
        })
    }
}

/// The running liveness thread; finishing (or dropping) it writes the final state.
pub struct LivenessWriter {
    stop: Arc<AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl LivenessWriter {
    /// Writes the board's final state and stops the thread.
    pub fn finish(&mut self) {
        self.stop.store(true, Ordering::Release);
        if let Some(thread) = self.thread.take() {
            thread.thread().unpark();
            let _ = thread.join();
        }
    }
}

impl Drop for LivenessWriter {
    fn drop(&mut self) {
        self.finish();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write_state(path: &Path, state: &Liveness) {
        let mut bytes = Vec::new();
        state.encode(&mut bytes);
        write_atomically(path, &bytes).unwrap();
    }

    #[test]
    fn the_file_reads_back_what_was_written_and_names_what_is_wrong() {
        let mut state = Liveness::for_agents(vec![4, 9, 70_000]);
        state.tick = 12;
        state.work = 3;
        state.last_accepted_tick = vec![Some(11), None, Some(0)];
        state.last_accepted_ns = vec![1, 2, u64::MAX - 1];
        state.answering_since_ns = vec![5, 0, 7];
        state.answering_since_tick = vec![8, 0, 9];
        state.silent_ticks = vec![0, 12, 1];
        state.last_heard_ns = vec![10, 0, 20];
        let mut bytes = Vec::new();
        state.encode(&mut bytes);
        assert_eq!(bytes.len(), 8 + 8 + 16 + 7 * 8 * 3);
        assert_eq!(Liveness::decode(&bytes), Ok(state.clone()));
        let empty = Liveness::for_agents(Vec::new());
        empty.encode(&mut bytes);
        assert_eq!(Liveness::decode(&bytes), Ok(empty));

        state.encode(&mut bytes);
        let cut = Liveness::decode(&bytes[..bytes.len() - 8]).unwrap_err();
        assert!(cut.contains("for 3 agents"), "{cut}");
        let mut other = bytes.clone();
        other[8] = 99;
        let version = Liveness::decode(&other).unwrap_err();
        assert!(version.contains("schema version 99"), "{version}");
        let json = Liveness::decode(b"{\"schema_version\":3}").unwrap_err();
        assert!(json.contains("magic"), "{json}");
    }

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
        let mut state = Liveness::for_agents(vec![0; 2]);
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

    #[test]
    fn an_answering_run_starts_at_its_first_command_after_a_served_silence() {
        let board = LivenessBoard::new(1);
        let mut timing = TickTiming::new(1);
        let mut state = Liveness::for_agents(vec![0]);
        let mut since_after = |tick: u64, ns: u64, coasted: bool| {
            timing.accepted_ns = vec![ns];
            timing.coasted = coasted;
            board.record(tick, &timing);
            board.copy_into(&mut state);
            assert_eq!(
                state.answering_since_ns[0],
                state.answering_since_tick[0] * 100
            );
            state.answering_since_ns[0]
        };
        assert_eq!(since_after(1, 100, false), 100, "the first command ever");
        assert_eq!(since_after(2, 200, false), 100);
        assert_eq!(since_after(3, 0, true), 100, "a coasted tick breaks no run");
        assert_eq!(since_after(4, 400, false), 100);
        assert_eq!(
            since_after(5, 0, false),
            100,
            "silent, not answering again yet"
        );
        assert_eq!(since_after(6, 600, false), 600, "a new run");
        assert_eq!(since_after(7, 700, false), 600);
    }

    #[test]
    fn a_late_answer_is_no_silence_but_ends_the_run_of_answers() {
        let board = LivenessBoard::new(1);
        let mut timing = TickTiming::new(1);
        let mut state = Liveness::for_agents(vec![0]);
        let mut after = |tick: u64, accepted: u64, late: u64| {
            timing.accepted_ns = vec![accepted];
            timing.late_ns = vec![late];
            board.record(tick, &timing);
            board.copy_into(&mut state);
            (
                state.silent_ticks[0],
                state.last_heard_ns[0],
                state.answering_since_ns[0],
            )
        };
        assert_eq!(after(1, 100, 0), (0, 100, 100));
        assert_eq!(after(2, 0, 0), (1, 100, 100), "silent");
        assert_eq!(after(3, 0, 350), (0, 350, 100), "heard, late");
        assert_eq!(after(4, 0, 0), (1, 350, 100));
        assert_eq!(after(5, 0, 550), (0, 550, 100));
        assert_eq!(
            after(6, 600, 0),
            (0, 600, 600),
            "a new run after the misses"
        );
        assert_eq!(state.last_accepted_ns, vec![600]);
    }

    #[test]
    fn the_reader_parses_a_new_file_only() {
        let dir = std::env::temp_dir().join(format!("liveness-reader-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join(LIVENESS_FILE);
        let mut reader = LivenessReader::default();
        assert!(reader.read(&path).is_none(), "no file yet");
        let mut state = Liveness::for_agents(vec![4, 9]);
        state.tick = 7;
        write_state(&path, &state);
        assert_eq!(reader.read(&path).map(|l| l.tick), Some(7));
        // The same file, its bytes spoiled but its time kept: not parsed again.
        let modified = std::fs::metadata(&path).unwrap().modified().unwrap();
        std::fs::write(&path, b"not liveness").unwrap();
        let file = std::fs::File::options().write(true).open(&path).unwrap();
        file.set_modified(modified).unwrap();
        assert_eq!(reader.read(&path).map(|l| l.tick), Some(7));
        // A new file renamed over it is.
        state.tick = 8;
        write_state(&path, &state);
        assert_eq!(reader.read(&path).map(|l| l.tick), Some(8));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn the_writer_keeps_the_file_current_on_its_own_and_writes_the_end() {
        let dir = std::env::temp_dir().join(format!("liveness-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join(LIVENESS_FILE);
        let board = Arc::new(LivenessBoard::new(1));
        let config = LivenessConfig {
            path: path.clone(),
            every: Duration::from_millis(1),
        };
        let tracker = LivenessTracker::new(config, vec![4], board.clone());
        let mut writer = tracker.spawn().unwrap();
        let mut timing = TickTiming::new(1);
        timing.accepted_ns = vec![900];
        board.record(41, &timing);
        // No frame, no recorder: the file still follows the board.
        let read = || Liveness::read(&path).map(|l| l.tick).ok();
        let mut seen = None;
        for _ in 0..5000 {
            seen = read();
            if seen == Some(41) {
                break;
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        assert_eq!(seen, Some(41));
        board.record(42, &timing);
        board.advance();
        writer.finish();
        assert_eq!(
            read(),
            Some(42),
            "the final state is written before finish returns"
        );
        let last = Liveness::read(&path).unwrap();
        assert_eq!(last.work, 1, "work besides ticks is published too");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
