//! What every missed agent-tick is charged to (platform, runtime, controller, link), and the split of a run's misses.

use std::collections::{BTreeMap, HashMap};

use serde::{Deserialize, Serialize};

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

impl MissSplit {
    pub(crate) fn add(&mut self, cause: Cause, ticks: u64) {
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
