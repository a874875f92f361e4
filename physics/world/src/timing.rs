//! How the runtime served one tick, as the pipeline and the recorder read it.

/// The runtime's view of one tick, carried to the recorder thread for live telemetry.
#[derive(Clone, Debug, Default)]
pub struct TickTiming {
    /// Scheduled release -> every expected command in (or the deadline).
    pub tick_latency_ns: u64,
    /// Agents that missed this tick.
    pub misses: u32,
    /// When this tick was scheduled to start (`CLOCK_MONOTONIC` ns; 0 in the simulator).
    pub release_ns: u64,
    /// When each agent's measurement was published, 0 when it was not.
    pub published_ns: Vec<u64>,
    /// Control-loop latency of each agent's accepted command, 0 when none was accepted.
    pub control_loop_ns: Vec<u64>,
    /// When physics received each agent's accepted command (`CLOCK_MONOTONIC` ns), 0 when none
    /// was accepted: what supervision reads to see an agent answer.
    pub accepted_ns: Vec<u64>,
    /// When physics received a late answer of each agent (a command for an earlier tick), 0
    /// when none came: the agent is alive, only slow, which supervision must not take for a
    /// hang.
    pub late_ns: Vec<u64>,
    /// Physics could not serve this tick (its own stall): coasted, no agent was asked.
    pub coasted: bool,
}

impl TickTiming {
    /// Zero timing for a swarm of `agents`.
    pub fn new(agents: usize) -> TickTiming {
        TickTiming {
            tick_latency_ns: 0,
            misses: 0,
            release_ns: 0,
            published_ns: vec![0; agents],
            control_loop_ns: vec![0; agents],
            accepted_ns: vec![0; agents],
            late_ns: vec![0; agents],
            coasted: false,
        }
    }

    /// Back to zero for the next tick (allocation-free).
    pub fn clear(&mut self) {
        self.tick_latency_ns = 0;
        self.misses = 0;
        self.release_ns = 0;
        self.published_ns.fill(0);
        self.control_loop_ns.fill(0);
        self.accepted_ns.fill(0);
        self.late_ns.fill(0);
        self.coasted = false;
    }

    /// Copies `other` in (allocation-free: both are sized for the swarm).
    pub fn copy_from(&mut self, other: &TickTiming) {
        self.tick_latency_ns = other.tick_latency_ns;
        self.misses = other.misses;
        self.release_ns = other.release_ns;
        self.published_ns.copy_from_slice(&other.published_ns);
        self.control_loop_ns.copy_from_slice(&other.control_loop_ns);
        self.accepted_ns.copy_from_slice(&other.accepted_ns);
        self.late_ns.copy_from_slice(&other.late_ns);
        self.coasted = other.coasted;
    }
}
