//! Every missed agent-tick with the timestamps that explain it. Physics knows at the deadline
//! only that a command is missing; why it is missing shows later, when the agent's answer to
//! that tick comes in stale (with its wake-up and send stamps), when it answers a later tick
//! first (it never took this measurement), or never (dead, hung, restarting). The loop keeps
//! each agent's open misses in a fixed ring and resolves them as commands arrive; a resolved
//! miss goes to a writer thread over a bounded channel and from there to `misses.csv`. The
//! orchestrator, which runs the platform probe, attributes each one (platform, runtime,
//! controller) from these timestamps and the probe's stalls. The loop's side does not allocate
//! or block: a full channel drops the record and counts it.

use crossbeam::channel::{bounded, Receiver, RecvTimeoutError, Sender, TrySendError};
use serde::{Deserialize, Serialize};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};
use swarm_model::messages::Command;
use swarm_world::Rejection;

/// Open misses kept one by one per agent; older ones of a longer silence are kept as one run.
const OPEN_PER_AGENT: usize = 16;
/// Resolved misses in flight to the writer.
const CHANNEL_CAPACITY: usize = 16_384;
/// Where physics writes its records, in the run's status folder (the orchestrator writes the
/// run's `misses.csv` from it, with each miss's cause).
pub const MISSES_FILE: &str = "misses-raw.csv";
/// The header of `misses.csv`.
pub const MISSES_HEADER: &str = "agent_id,tick,ticks,answer,release_ns,published_ns,deadline_ns,\
answered_tick,woke_ns,process_woke_ns,sent_ns,received_ns,busy_until_ns,ipc_error";

/// What became of the command a miss was missing.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Answer {
    /// It came after the deadline (`woke_ns`, `sent_ns`, `received_ns` are its own).
    Late,
    /// The agent answered a later tick first, so it never took this measurement (the stamps
    /// are that later answer's; `busy_until_ns` is when it sent the answer before).
    Skipped,
    /// It came in time but was refused (NaN, out of bounds, wrong agent or format).
    Rejected,
    /// Nothing came: the agent was dead, hung or restarting (its next command, if any, came
    /// from a restarted controller) or silent when the run ended.
    None,
}

impl Answer {
    pub fn name(self) -> &'static str {
        match self {
            Answer::Late => "late",
            Answer::Skipped => "skipped",
            Answer::Rejected => "rejected",
            Answer::None => "none",
        }
    }

    pub fn from_name(name: &str) -> Option<Answer> {
        [
            Answer::Late,
            Answer::Skipped,
            Answer::Rejected,
            Answer::None,
        ]
        .into_iter()
        .find(|a| a.name() == name)
    }
}

/// One missed agent-tick (or `ticks` consecutive unanswered ones), on physics's clock.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct MissRecord {
    pub agent_id: u32,
    pub tick: u64,
    /// Consecutive ticks this record stands for (only unanswered runs are merged).
    pub ticks: u64,
    pub answer: Answer,
    /// The tick's scheduled release.
    pub release_ns: u64,
    /// When its measurement went out (0: it did not).
    pub published_ns: u64,
    /// When the collection gave up on it.
    pub deadline_ns: u64,
    /// The tick the answer was for (a skipped miss: the later one), 0 without an answer.
    pub answered_tick: u64,
    pub woke_ns: u64,
    /// When the agent's process started on the batch the answer came from (its first
    /// controller's start): with several agents per process, the controllers before this one
    /// ran from then to `woke_ns`.
    pub process_woke_ns: u64,
    pub sent_ns: u64,
    pub received_ns: u64,
    /// When the agent sent the answer before this one (0: none yet).
    pub busy_until_ns: u64,
    /// A loan, send or notify for the agent's process failed this tick.
    pub ipc_error: bool,
}

impl MissRecord {
    /// The record as one line of `misses.csv` (see [`MISSES_HEADER`]).
    pub fn csv_line(&self) -> String {
        format!(
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            self.agent_id,
            self.tick,
            self.ticks,
            self.answer.name(),
            self.release_ns,
            self.published_ns,
            self.deadline_ns,
            self.answered_tick,
            self.woke_ns,
            self.process_woke_ns,
            self.sent_ns,
            self.received_ns,
            self.busy_until_ns,
            u8::from(self.ipc_error)
        )
    }

    /// A line of `misses.csv` read back; `None` if it is not one.
    pub fn parse_csv_line(line: &str) -> Option<MissRecord> {
        let f: Vec<&str> = line.trim_end().split(',').collect();
        if f.len() != 14 {
            return None;
        }
        let n = |i: usize| f[i].parse::<u64>().ok();
        Some(MissRecord {
            agent_id: f[0].parse().ok()?,
            tick: n(1)?,
            ticks: n(2)?,
            answer: Answer::from_name(f[3])?,
            release_ns: n(4)?,
            published_ns: n(5)?,
            deadline_ns: n(6)?,
            answered_tick: n(7)?,
            woke_ns: n(8)?,
            process_woke_ns: n(9)?,
            sent_ns: n(10)?,
            received_ns: n(11)?,
            busy_until_ns: n(12)?,
            ipc_error: match f[13] {
                "0" => false,
                "1" => true,
                _ => return None,
            },
        })
    }

    /// `ticks` consecutive unanswered misses from `first`.
    fn unanswered_run(first: &OpenMiss, agent_id: u32, ticks: u64) -> MissRecord {
        MissRecord {
            ticks,
            ..MissRecord::unanswered(first, agent_id)
        }
    }

    /// This record resolved as `answer` by `command`, with the stamps physics took of it.
    fn resolved(self, answer: Answer, command: &Command, stamps: AnswerStamps) -> MissRecord {
        MissRecord {
            answer,
            answered_tick: command.tick,
            woke_ns: command.woke_ns,
            process_woke_ns: stamps.process_woke_ns,
            sent_ns: command.sent_ns,
            received_ns: stamps.received_ns,
            busy_until_ns: stamps.busy_until_ns,
            ..self
        }
    }

    fn unanswered(open: &OpenMiss, agent_id: u32) -> MissRecord {
        MissRecord {
            agent_id,
            tick: open.tick,
            ticks: 1,
            answer: Answer::None,
            release_ns: open.release_ns,
            published_ns: open.published_ns,
            deadline_ns: open.deadline_ns,
            answered_tick: 0,
            woke_ns: 0,
            process_woke_ns: 0,
            sent_ns: 0,
            received_ns: 0,
            busy_until_ns: 0,
            ipc_error: open.ipc_error,
        }
    }
}

/// What physics knows of an answer besides the command itself.
#[derive(Clone, Copy)]
struct AnswerStamps {
    received_ns: u64,
    process_woke_ns: u64,
    busy_until_ns: u64,
}

#[derive(Clone, Copy, Debug, Default)]
struct OpenMiss {
    tick: u64,
    release_ns: u64,
    published_ns: u64,
    deadline_ns: u64,
    ipc_error: bool,
}

/// The loop's side: each agent's open misses, resolved as its commands come in.
pub struct MissTracker {
    ids: Vec<u32>,
    /// `OPEN_PER_AGENT` slots per agent, oldest first, `open_len[a]` of them in use.
    open: Vec<OpenMiss>,
    open_len: Vec<usize>,
    /// When each agent sent its last well-formed command.
    last_sent_ns: Vec<u64>,
    /// The tick of each agent's last refused command (+1; 0: none).
    rejected_tick: Vec<u64>,
    /// The sequence number of each agent's last command: a restarted controller counts anew.
    last_sequence: Vec<u64>,
    /// Each agent's misses older than its ring, as one run: the first and how many.
    overflow: Vec<Option<(OpenMiss, u64)>>,
    out: Option<Sender<MissRecord>>,
    /// Records the writer could not take.
    pub dropped: u64,
}

impl MissTracker {
    /// A tracker for the agents `ids` sending to `out` (none: misses are tracked, not kept).
    pub fn new(ids: &[u32], out: Option<Sender<MissRecord>>) -> MissTracker {
        let n = ids.len();
        MissTracker {
            ids: ids.to_vec(),
            open: vec![OpenMiss::default(); n * OPEN_PER_AGENT],
            open_len: vec![0; n],
            last_sent_ns: vec![0; n],
            rejected_tick: vec![0; n],
            last_sequence: vec![0; n],
            overflow: vec![None; n],
            out,
            dropped: 0,
        }
    }

    fn emit(&mut self, record: MissRecord) {
        if let Some(out) = &self.out {
            if let Err(TrySendError::Full(_) | TrySendError::Disconnected(_)) = out.try_send(record)
            {
                self.dropped += 1;
            }
        }
    }

    fn slots(&mut self, agent: usize) -> &mut [OpenMiss] {
        &mut self.open[agent * OPEN_PER_AGENT..(agent + 1) * OPEN_PER_AGENT]
    }

    /// A command read for agent index `agent` (whatever its verdict) at `received_ns`, from a
    /// batch whose process started on it at `process_woke_ns`.
    pub fn on_command(
        &mut self,
        agent: usize,
        command: &Command,
        verdict: Result<(), Rejection>,
        received_ns: u64,
        process_woke_ns: u64,
    ) {
        match verdict {
            Ok(()) | Err(Rejection::Stale) => {}
            Err(Rejection::Duplicate | Rejection::FutureTick) => return,
            Err(_) => {
                self.rejected_tick[agent] = command.tick.wrapping_add(1);
                return;
            }
        }
        let stamps = AnswerStamps {
            received_ns,
            process_woke_ns,
            busy_until_ns: self.last_sent_ns[agent],
        };
        self.last_sent_ns[agent] = command.sent_ns;
        let restarted = command.sequence <= self.last_sequence[agent];
        self.last_sequence[agent] = command.sequence;
        if let Some((first, ticks)) = self.overflow[agent].take() {
            let record = MissRecord::unanswered_run(&first, self.ids[agent], ticks);
            self.emit(if restarted {
                record
            } else {
                record.resolved(Answer::Skipped, command, stamps)
            });
        }
        let len = self.open_len[agent];
        let resolved = self.slots(agent)[..len]
            .iter()
            .take_while(|m| m.tick <= command.tick)
            .count();
        for k in 0..resolved {
            let m = self.slots(agent)[k];
            let answer = if m.tick == command.tick {
                Answer::Late
            } else {
                Answer::Skipped
            };
            let record = MissRecord::unanswered(&m, self.ids[agent]);
            self.emit(if restarted && answer == Answer::Skipped {
                record
            } else {
                record.resolved(answer, command, stamps)
            });
        }
        self.slots(agent).copy_within(resolved..len, 0);
        self.open_len[agent] = len - resolved;
    }

    /// Agent index `agent` had no valid command for `tick` when its collection ended at
    /// `deadline_ns`.
    pub fn on_miss(
        &mut self,
        agent: usize,
        tick: u64,
        release_ns: u64,
        published_ns: u64,
        deadline_ns: u64,
        ipc_error: bool,
    ) {
        let open = OpenMiss {
            tick,
            release_ns,
            published_ns,
            deadline_ns,
            ipc_error,
        };
        if self.rejected_tick[agent] == tick.wrapping_add(1) {
            let record = MissRecord {
                answer: Answer::Rejected,
                answered_tick: tick,
                ..MissRecord::unanswered(&open, self.ids[agent])
            };
            self.emit(record);
            return;
        }
        let len = self.open_len[agent];
        if len == OPEN_PER_AGENT {
            let oldest = self.slots(agent)[0];
            match &mut self.overflow[agent] {
                Some((first, ticks)) if first.tick + *ticks == oldest.tick => *ticks += 1,
                run => {
                    if let Some((first, ticks)) = run.take() {
                        self.emit(MissRecord::unanswered_run(&first, self.ids[agent], ticks));
                    }
                    self.overflow[agent] = Some((oldest, 1));
                }
            }
            self.slots(agent).copy_within(1.., 0);
            self.slots(agent)[OPEN_PER_AGENT - 1] = open;
        } else {
            self.slots(agent)[len] = open;
            self.open_len[agent] = len + 1;
        }
    }

    /// The run is over: every miss still open was never answered.
    pub fn finish(&mut self) {
        for a in 0..self.ids.len() {
            if let Some((first, ticks)) = self.overflow[a].take() {
                self.emit(MissRecord::unanswered_run(&first, self.ids[a], ticks));
            }
            for k in 0..self.open_len[a] {
                let m = self.slots(a)[k];
                self.emit(MissRecord::unanswered(&m, self.ids[a]));
            }
            self.open_len[a] = 0;
        }
        self.out = None;
    }
}

/// The writer thread and the channel's sending end for the loop.
pub struct MissLog {
    thread: JoinHandle<std::io::Result<u64>>,
}

impl MissLog {
    /// Starts the thread writing `path`; the sender goes to the loop's [`MissTracker`].
    pub fn start(path: &Path) -> std::io::Result<(MissLog, Sender<MissRecord>)> {
        let (tx, rx) = bounded(CHANNEL_CAPACITY);
        let file = std::fs::File::create(path)?;
        let path: PathBuf = path.to_path_buf();
        let thread = std::thread::Builder::new()
            .name("misses".into())
            .spawn(move || {
                write_misses(BufWriter::new(file), &rx).map_err(|e| annotate(e, &path))
            })?;
        Ok((MissLog { thread }, tx))
    }

    /// Waits for the writer (every sender must be gone); the records it wrote.
    pub fn finish(self) -> std::io::Result<u64> {
        self.thread
            .join()
            .unwrap_or_else(|_| Err(std::io::Error::other("the misses writer panicked")))
    }
}

fn annotate(e: std::io::Error, path: &Path) -> std::io::Error {
    std::io::Error::new(e.kind(), format!("{}: {e}", path.display()))
}

/// Writes every record, merging consecutive unanswered ticks of one agent into one line, and
/// flushes at least every 100 ms so a run that dies keeps what it had.
fn write_misses(mut out: impl Write, rx: &Receiver<MissRecord>) -> std::io::Result<u64> {
    writeln!(out, "{MISSES_HEADER}")?;
    let mut pending: Vec<MissRecord> = Vec::new();
    let mut written = 0;
    let mut flush = |out: &mut dyn Write, pending: &mut Vec<MissRecord>| -> std::io::Result<()> {
        for r in pending.drain(..) {
            writeln!(out, "{}", r.csv_line())?;
            written += 1;
        }
        out.flush()
    };
    let every = Duration::from_millis(100);
    let mut flushed = Instant::now();
    loop {
        let received = rx.recv_timeout(every);
        if flushed.elapsed() >= every {
            flush(&mut out, &mut pending)?;
            flushed = Instant::now();
        }
        match received {
            Ok(r) => {
                let merged = pending.iter_mut().rev().find(|p| p.agent_id == r.agent_id);
                match merged {
                    Some(p)
                        if p.answer == Answer::None
                            && r.answer == Answer::None
                            && r.tick == p.tick + p.ticks =>
                    {
                        p.ticks += 1;
                    }
                    _ => pending.push(r),
                }
            }
            Err(RecvTimeoutError::Timeout) => {}
            Err(RecvTimeoutError::Disconnected) => {
                flush(&mut out, &mut pending)?;
                return Ok(written);
            }
        }
    }
}

#[cfg(test)]
mod tests;
