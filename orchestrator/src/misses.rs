//! Every missed agent-tick explained: platform, runtime or controller. Physics records each
//! miss with the timestamps of its control loop on its own clock ([`physics::misses`]); the
//! platform probe on each core records when that core was stalled ([`crate::floor`]). A miss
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

use crate::floor::{CoreFloor, Stall};
use physics::misses::{Answer, MissRecord};
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, HashMap};
use std::io::{BufRead, Seek, SeekFrom};
use std::path::{Path, PathBuf};

/// Why an agent-tick was missed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Cause {
    /// Physics published late while its core was stalled.
    PhysicsStalled,
    /// Physics published late with its core free: its own work, or its wake-up.
    PhysicsLate,
    /// The agent woke late while its core was stalled.
    AgentStalled,
    /// The agent woke late with its core free: scheduling, IPC, processes per core.
    AgentWokeLate,
    /// The controller's compute ran over while its core was stalled.
    ComputeStalled,
    /// The controller's compute ran over the budget on a free core.
    ComputeOverBudget,
    /// The command was sent in time, physics read it late, its core stalled.
    ReadStalled,
    /// The command was sent in time, physics read it late on a free core.
    ReadLate,
    /// The stage's own core was free, but another core of the run was stalled over it: on a
    /// VM one descheduled vCPU holds up the others (TLB shootdowns, kernel locks it holds).
    OtherCoreStalled,
    /// A remote agent's measurement or command crossed the network link late (its wake or
    /// read stage, which the link is part of, took the most of the deadline).
    LinkSlow,
    /// A loan, send or notify for the agent's process failed.
    IpcError,
    /// The command came in time and was refused (NaN, out of bounds, wrong agent or format).
    RejectedCommand,
    /// No answer: the agent was dead, hung, restarting or safe-stopped.
    NoAnswer,
    /// No record of the miss (its record was dropped, or the run ended before it was written).
    Unexplained,
}

/// Who a cause is charged to.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Charge {
    Platform,
    Runtime,
    Controller,
    /// A fault of the agent (supervision's business).
    AgentDown,
    /// The network link to a remote agent.
    Link,
    Unexplained,
}

impl Charge {
    pub fn name(self) -> &'static str {
        match self {
            Charge::Platform => "platform",
            Charge::Runtime => "runtime",
            Charge::Controller => "controller",
            Charge::AgentDown => "agent-down",
            Charge::Link => "link",
            Charge::Unexplained => "unexplained",
        }
    }
}

impl Cause {
    pub const ALL: [Cause; 14] = [
        Cause::PhysicsStalled,
        Cause::PhysicsLate,
        Cause::AgentStalled,
        Cause::AgentWokeLate,
        Cause::ComputeStalled,
        Cause::ComputeOverBudget,
        Cause::ReadStalled,
        Cause::ReadLate,
        Cause::OtherCoreStalled,
        Cause::LinkSlow,
        Cause::IpcError,
        Cause::RejectedCommand,
        Cause::NoAnswer,
        Cause::Unexplained,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Cause::PhysicsStalled => "physics-stalled",
            Cause::PhysicsLate => "physics-late",
            Cause::AgentStalled => "agent-stalled",
            Cause::AgentWokeLate => "agent-woke-late",
            Cause::ComputeStalled => "compute-stalled",
            Cause::ComputeOverBudget => "compute-over-budget",
            Cause::ReadStalled => "read-stalled",
            Cause::ReadLate => "read-late",
            Cause::OtherCoreStalled => "other-core-stalled",
            Cause::LinkSlow => "link-slow",
            Cause::IpcError => "ipc-error",
            Cause::RejectedCommand => "rejected-command",
            Cause::NoAnswer => "no-answer",
            Cause::Unexplained => "unexplained",
        }
    }

    pub fn charge(self) -> Charge {
        match self {
            Cause::PhysicsStalled
            | Cause::AgentStalled
            | Cause::ComputeStalled
            | Cause::ReadStalled
            | Cause::OtherCoreStalled => Charge::Platform,
            Cause::PhysicsLate | Cause::AgentWokeLate | Cause::ReadLate | Cause::IpcError => {
                Charge::Runtime
            }
            Cause::ComputeOverBudget | Cause::RejectedCommand => Charge::Controller,
            Cause::NoAnswer => Charge::AgentDown,
            Cause::LinkSlow => Charge::Link,
            Cause::Unexplained => Charge::Unexplained,
        }
    }
}

/// The misses of a run by whom they are charged to, and by cause.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MissSplit {
    /// Every missed agent-tick (the command book's count).
    pub total: u64,
    pub platform: u64,
    /// The headline: misses the runtime itself caused.
    pub runtime: u64,
    pub controller: u64,
    pub agent_down: u64,
    /// Misses of remote agents whose network link was the slow part.
    #[serde(default)]
    pub link: u64,
    pub unexplained: u64,
    /// Cause name -> agent-ticks.
    pub by_cause: BTreeMap<String, u64>,
}

impl MissSplit {
    fn add(&mut self, cause: Cause, ticks: u64) {
        let slot = match cause.charge() {
            Charge::Platform => &mut self.platform,
            Charge::Runtime => &mut self.runtime,
            Charge::Controller => &mut self.controller,
            Charge::AgentDown => &mut self.agent_down,
            Charge::Link => &mut self.link,
            Charge::Unexplained => &mut self.unexplained,
        };
        *slot += ticks;
        *self.by_cause.entry(cause.name().to_string()).or_default() += ticks;
    }

    /// Settles against the command book's count: misses without a record are unexplained.
    pub fn settle(&mut self, book_misses: u64) {
        let explained =
            self.platform + self.runtime + self.controller + self.agent_down + self.link;
        let recorded = explained + self.unexplained;
        if book_misses > recorded {
            self.add(Cause::Unexplained, book_misses - recorded);
        }
        self.total = book_misses.max(recorded);
    }

    /// `runtime 3, platform 110, controller 0, agent down 7`
    pub fn brief(&self) -> String {
        let mut s = format!(
            "runtime {}, platform {}, controller {}",
            self.runtime, self.platform, self.controller
        );
        if self.agent_down > 0 {
            s += &format!(", agent down {}", self.agent_down);
        }
        if self.link > 0 {
            s += &format!(", link {}", self.link);
        }
        if self.unexplained > 0 {
            s += &format!(", unexplained {}", self.unexplained);
        }
        s
    }
}

/// Which core each agent process and physics ran on (`None`: not pinned, any core).
#[derive(Clone, Debug, Default)]
pub struct RunCores {
    pub physics: Option<usize>,
    /// Agent id -> its process's core.
    pub agents: HashMap<u32, Option<usize>>,
    /// Agents served on other hosts: their wake-up and read stages cross the network link,
    /// and their own cores are not probed.
    pub remote: Vec<u32>,
}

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
