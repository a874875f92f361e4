//! Every missed agent-tick explained: platform, runtime or controller. Physics records each
//! miss with the timestamps of its control loop on its own clock ([`physics::misses`]); the
//! platform probe on each core records when that core was stalled (the floor probe of the processes layer). A miss
//! is charged to the stage of its loop that took the largest share of the deadline:
//!
//! | stage | from | to | on the core of | stalled there | not stalled |
//! |---|---|---|---|---|---|
//! | physics | release | measurement published | physics | platform | runtime |
//! | wake | published | the agent's process starts on the batch | the agent | platform | runtime |
//! | compute | the process starts | the command is sent | the agent | platform | controller |
//! | read | the command is sent | the deadline | physics | platform | runtime |
//!
//! each stage cut at the deadline. The core counts as stalled when the probe's stalls cover
//! at least half of the stage; when only another core of the run was, the miss is the
//! platform's too (`other-core-stalled`: on a VM a descheduled vCPU holds up the others). An agent that answered a later tick first never took the
//! measurement: it was still computing an earlier one (compute, to when it sent that) or
//! asleep (wake, to when it woke). A refused command is the controller's; a failed IPC call
//! the runtime's; no answer at all (dead, hung, restarting, safe-stopped) a fault of the agent.
//! A remote agent's wake and read stages cross the network: when one of them is the largest,
//! the miss is the link's (`link-slow`); its compute is its controller's (its host's cores are
//! not probed).

pub use crate::contract::misses::{Cause, MissSplit, RunCores};

use crate::contract::floor::{CoreFloor, Stall};
use physics::misses::{Answer, MissRecord};
use std::collections::BTreeMap;
use std::io::{BufRead, Seek, SeekFrom};
use std::path::{Path, PathBuf};

/// Charges misses to their causes from the probe's stalls.
pub struct MissClassifier {
    cores: RunCores,
    /// Core -> its stalls, in time order.
    stalls: BTreeMap<usize, Vec<Stall>>,
}

#[derive(Clone, Copy, PartialEq, Eq)]
enum Stage {
    Physics,
    Wake,
    Compute,
    Read,
}

impl MissClassifier {
    pub fn new(cores: RunCores) -> MissClassifier {
        MissClassifier {
            cores,
            stalls: BTreeMap::new(),
        }
    }

    /// More stalls of `core`, later than those it has.
    pub fn add_stalls(&mut self, core: usize, stalls: impl IntoIterator<Item = Stall>) {
        self.stalls.entry(core).or_default().extend(stalls);
    }

    /// How long `core` (any core, the worst, when `None`) was stalled within `[from, to)`.
    fn stalled_ns(&self, core: Option<usize>, from: u64, to: u64) -> u64 {
        let on = |stalls: &Vec<Stall>| -> u64 {
            let first = stalls.partition_point(|s| s.end_ns <= from);
            stalls[first..]
                .iter()
                .take_while(|s| s.start_ns < to)
                .map(|s| s.end_ns.min(to).saturating_sub(s.start_ns.max(from)))
                .sum()
        };
        match core {
            Some(c) => self.stalls.get(&c).map_or(0, on),
            None => self.stalls.values().map(on).max().unwrap_or(0),
        }
    }

    pub fn classify(&self, r: &MissRecord) -> Cause {
        match r.answer {
            _ if r.ipc_error || r.published_ns == 0 => return Cause::IpcError,
            Answer::None => return Cause::NoAnswer,
            Answer::Rejected => return Cause::RejectedCommand,
            Answer::Late | Answer::Skipped => {}
        }
        let deadline = r.deadline_ns.max(r.release_ns);
        let cut = |t: u64| t.clamp(r.release_ns, deadline);
        let (p, w, x) = (cut(r.published_ns), cut(r.woke_ns), cut(r.sent_ns));
        // The agent's process woke at `pw`; the controllers it stepped before this agent's ran
        // from then to `w`: compute, not wake-up.
        let pw = match r.process_woke_ns {
            0 => w,
            t => cut(t).clamp(p, w.max(p)),
        };
        let busy = cut(r.busy_until_ns);
        let stages: [(Stage, u64, u64); 4] = match r.answer {
            Answer::Skipped if busy > p => [
                (Stage::Physics, r.release_ns, p),
                (Stage::Compute, p, busy),
                (Stage::Wake, busy, pw.max(busy)),
                (Stage::Read, deadline, deadline),
            ],
            Answer::Skipped => [
                (Stage::Physics, r.release_ns, p),
                (Stage::Wake, p, pw),
                (Stage::Compute, deadline, deadline),
                (Stage::Read, deadline, deadline),
            ],
            _ => [
                (Stage::Physics, r.release_ns, p),
                (Stage::Wake, p, pw),
                (Stage::Compute, pw, x.max(pw)),
                (Stage::Read, x.max(pw), deadline),
            ],
        };
        let (stage, from, to) = stages.into_iter().fold(stages[0], |best, s| {
            if s.2 - s.1 > best.2 - best.1 {
                s
            } else {
                best
            }
        });
        if self.cores.remote.contains(&r.agent_id) {
            // A remote agent's stamps are placed on physics's clock by an estimate, so its
            // wake-up can read as before the publish and the stages beside physics's as empty:
            // physics counts only when it took half the deadline itself.
            let physics_late = 2 * (p - r.release_ns) >= deadline - r.release_ns;
            match stage {
                Stage::Physics if physics_late => {}
                // The remote host's cores are not probed: its compute is its controller's.
                Stage::Compute => return Cause::ComputeOverBudget,
                _ => return Cause::LinkSlow,
            }
        }
        let core = match stage {
            Stage::Physics | Stage::Read => self.cores.physics,
            Stage::Wake | Stage::Compute => self.cores.agents.get(&r.agent_id).copied().flatten(),
        };
        let covers = |ns: u64| 2 * ns >= (to - from).max(1);
        let stalled = covers(self.stalled_ns(core, from, to));
        if !stalled && covers(self.stalled_ns(None, from, to)) {
            return Cause::OtherCoreStalled;
        }
        match (stage, stalled) {
            (Stage::Physics, true) => Cause::PhysicsStalled,
            (Stage::Physics, false) => Cause::PhysicsLate,
            (Stage::Wake, true) => Cause::AgentStalled,
            (Stage::Wake, false) => Cause::AgentWokeLate,
            (Stage::Compute, true) => Cause::ComputeStalled,
            (Stage::Compute, false) => Cause::ComputeOverBudget,
            (Stage::Read, true) => Cause::ReadStalled,
            (Stage::Read, false) => Cause::ReadLate,
        }
    }
}

/// Reads physics's miss records as they are written: whole lines only, from where it last
/// stopped.
pub struct MissReader {
    path: PathBuf,
    offset: u64,
}

impl MissReader {
    pub fn new(path: &Path) -> MissReader {
        MissReader {
            path: path.to_path_buf(),
            offset: 0,
        }
    }

    /// The records written since the last call (none while the file does not exist).
    pub fn read_new(&mut self) -> Vec<MissRecord> {
        let Ok(mut file) = std::fs::File::open(&self.path) else {
            return Vec::new();
        };
        if file.seek(SeekFrom::Start(self.offset)).is_err() {
            return Vec::new();
        }
        let mut reader = std::io::BufReader::new(file);
        let mut records = Vec::new();
        let mut line = String::new();
        while let Ok(n) = reader.read_line(&mut line) {
            if n == 0 || !line.ends_with('\n') {
                break;
            }
            self.offset += n as u64;
            if let Some(r) = MissRecord::parse_csv_line(&line) {
                records.push(r);
            }
            line.clear();
        }
        records
    }
}

/// The run's misses as they are explained: the split so far and every record with its cause.
pub struct MissAccount {
    pub classifier: MissClassifier,
    reader: MissReader,
    pub split: MissSplit,
    /// Every record with its cause, for `misses.csv` (none in a live account).
    pub explained: Vec<(MissRecord, Cause)>,
    keep: usize,
}

/// Records kept for `misses.csv`; beyond, misses are only counted.
const KEEP_RECORDS: usize = 1 << 20;

impl MissAccount {
    /// An account that keeps only the split, as a run goes.
    pub fn live(raw: &Path, cores: RunCores) -> MissAccount {
        MissAccount {
            classifier: MissClassifier::new(cores),
            reader: MissReader::new(raw),
            split: MissSplit::default(),
            explained: Vec::new(),
            keep: 0,
        }
    }

    /// The whole run's account: every record in `raw` explained against every stall the
    /// probes saw, settled against the command book's count of misses.
    pub fn of_run(
        raw: &Path,
        cores: RunCores,
        floor: &[CoreFloor],
        book_misses: u64,
    ) -> MissAccount {
        let mut account = MissAccount {
            keep: KEEP_RECORDS,
            ..MissAccount::live(raw, cores)
        };
        for f in floor {
            account
                .classifier
                .add_stalls(f.core, f.stalls.iter().copied());
        }
        account.update();
        account.split.settle(book_misses);
        account
    }

    /// Reads and explains what physics wrote since the last call.
    pub fn update(&mut self) {
        for r in self.reader.read_new() {
            let cause = self.classifier.classify(&r);
            self.split.add(cause, r.ticks);
            if self.explained.len() < self.keep {
                self.explained.push((r, cause));
            }
        }
        self.split.total = self.split.platform
            + self.split.runtime
            + self.split.controller
            + self.split.agent_down
            + self.split.unexplained;
    }

    /// `misses.csv`: physics's columns, then `cause` and `charge`.
    pub fn write_csv(&self, path: &Path) -> std::io::Result<()> {
        use std::io::Write as _;
        let mut out = std::io::BufWriter::new(std::fs::File::create(path)?);
        writeln!(out, "{},cause,charge", physics::misses::MISSES_HEADER)?;
        for (r, cause) in &self.explained {
            let charge = cause.charge().name();
            writeln!(out, "{},{},{charge}", r.csv_line(), cause.name())?;
        }
        out.flush()
    }
}

/// `stalls.csv`: every stall the probes saw (`core,start_ns,end_ns`), what the misses were held
/// against.
pub fn write_stalls(floor: &[CoreFloor], path: &Path) -> std::io::Result<()> {
    use std::io::Write as _;
    let mut out = std::io::BufWriter::new(std::fs::File::create(path)?);
    writeln!(out, "core,start_ns,end_ns")?;
    for f in floor {
        for s in &f.stalls {
            writeln!(out, "{},{},{}", f.core, s.start_ns, s.end_ns)?;
        }
    }
    out.flush()
}

#[cfg(test)]
mod tests;
