//! The control-loop latency histograms (HdrHistogram, nanoseconds of the shared monotonic
//! clock), recorded by physics, which sees every timestamp of a tick: stamped on the tick,
//! binned by a thread of its own ([`LatencyStamps`]). Recording into a histogram of fixed range
//! does not allocate.
//!
//! Each kind is recorded twice: once over the whole swarm at 3 significant digits (the figures
//! every table and plot reports), once per agent at 2 (1 % resolution, `u32` counts). A
//! 3-digit histogram from 1 ns to 60 s is 221 KB; three per agent were 0.7 GB of histograms at
//! 1 024 agents and made every record a cache miss. Per agent at 2 digits they are 15 KB each.

mod binning;

pub use binning::LatencyStamps;
use hdrhistogram::{Counter, Histogram};
use serde::{Deserialize, Serialize};
use swarm_model::messages::Command;

/// Largest value a histogram holds: 60 s. Larger values are clamped and counted at the top.
pub const HIGHEST_NS: u64 = 60_000_000_000;
const SIGNIFICANT_DIGITS: u8 = 3;
/// Per agent: 1 % resolution.
pub const AGENT_SIGNIFICANT_DIGITS: u8 = 2;

/// What each histogram measures, in the order of [`AgentHistograms`].
pub const AGENT_KINDS: [&str; 3] = ["control_loop", "agent_wake", "agent_compute"];
/// Tick-level histograms.
pub const TICK_KINDS: [&str; 2] = ["tick_latency", "release_jitter"];

/// One agent's histogram of one kind.
pub type AgentHistogram = Histogram<u32>;

fn histogram() -> Histogram<u64> {
    Histogram::new_with_bounds(1, HIGHEST_NS, SIGNIFICANT_DIGITS).expect("static bounds are valid")
}

/// An empty per-agent histogram.
pub fn agent_histogram() -> AgentHistogram {
    Histogram::new_with_bounds(1, HIGHEST_NS, AGENT_SIGNIFICANT_DIGITS)
        .expect("static bounds are valid")
}

/// One agent's three histograms, or the swarm's.
pub struct AgentHistograms<T: Counter = u32> {
    /// Physics publish -> command received by physics.
    pub control_loop: Histogram<T>,
    /// Physics publish -> agent wakes.
    pub wake: Histogram<T>,
    /// Agent wakes -> command published.
    pub compute: Histogram<T>,
}

impl<T: Counter> AgentHistograms<T> {
    fn new(empty: fn() -> Histogram<T>) -> Self {
        AgentHistograms {
            control_loop: empty(),
            wake: empty(),
            compute: empty(),
        }
    }

    fn all(&self) -> [&Histogram<T>; 3] {
        [&self.control_loop, &self.wake, &self.compute]
    }

    fn record(&mut self, control_loop: u64, wake: u64, compute: u64) {
        self.control_loop.saturating_record(control_loop);
        self.wake.saturating_record(wake);
        self.compute.saturating_record(compute);
    }
}

/// A command's latencies, from its own timestamps and when physics received it.
#[derive(Clone, Copy, Debug, PartialEq)]
struct CommandLatencies {
    /// Physics publish -> command received by physics.
    control_loop: u64,
    /// Physics publish -> agent wakes.
    wake: u64,
    /// Agent wakes -> command published.
    compute: u64,
}

impl CommandLatencies {
    fn of(command: &Command, received_ns: u64) -> CommandLatencies {
        let published = command.measurement_published_ns;
        CommandLatencies {
            control_loop: received_ns.saturating_sub(published),
            wake: command.woke_ns.saturating_sub(published),
            compute: command.sent_ns.saturating_sub(command.woke_ns),
        }
    }
}

/// Every histogram of a run.
pub struct LatencyRecorder {
    ids: Vec<u32>,
    pub agents: Vec<AgentHistograms>,
    /// The agent kinds over the whole swarm, at full resolution.
    pub swarm: AgentHistograms<u64>,
    /// Scheduled release -> last expected command in (or the deadline).
    pub tick_latency: Histogram<u64>,
    /// Actual release - scheduled release.
    pub release_jitter: Histogram<u64>,
}

impl LatencyRecorder {
    pub fn new(ids: &[u32]) -> Self {
        LatencyRecorder {
            ids: ids.to_vec(),
            agents: ids
                .iter()
                .map(|_| AgentHistograms::new(agent_histogram))
                .collect(),
            swarm: AgentHistograms::new(histogram),
            tick_latency: histogram(),
            release_jitter: histogram(),
        }
    }

    /// Records the timestamps of a command received at `received_ns` straight into the
    /// histograms (a run stamps them through [`LatencyStamps`]); returns its control-loop
    /// latency.
    #[cfg(test)]
    pub fn record_command(&mut self, agent: usize, command: &Command, received_ns: u64) -> u64 {
        let latencies = CommandLatencies::of(command, received_ns);
        self.record_latencies(agent, latencies);
        latencies.control_loop
    }

    fn record_latencies(&mut self, agent: usize, l: CommandLatencies) {
        self.agents[agent].record(l.control_loop, l.wake, l.compute);
        self.swarm.record(l.control_loop, l.wake, l.compute);
    }

    pub fn record_tick(&mut self, release_ns: u64, started_ns: u64, complete_ns: u64) {
        self.release_jitter
            .saturating_record(started_ns.saturating_sub(release_ns));
        self.tick_latency
            .saturating_record(complete_ns.saturating_sub(release_ns));
    }

    /// The recorded values, for the orchestrator to rebuild the histograms exactly: the swarm's
    /// agent kinds, the tick kinds, then every agent's.
    pub fn export(&self) -> Vec<HistogramData> {
        let mut out: Vec<HistogramData> = AGENT_KINDS
            .iter()
            .zip(self.swarm.all())
            .map(|(kind, h)| HistogramData::of(kind, None, h))
            .collect();
        out.push(HistogramData::of(TICK_KINDS[0], None, &self.tick_latency));
        out.push(HistogramData::of(TICK_KINDS[1], None, &self.release_jitter));
        for (k, kind) in AGENT_KINDS.iter().enumerate() {
            for (a, h) in self.agents.iter().enumerate() {
                out.push(HistogramData::of(kind, Some(self.ids[a]), h.all()[k]));
            }
        }
        out
    }
}

/// A histogram as recorded values and their counts.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct HistogramData {
    pub kind: String,
    /// The agent, for a per-agent histogram (at [`AGENT_SIGNIFICANT_DIGITS`]); `None` for the
    /// swarm's and the tick's (at full resolution).
    pub agent: Option<u32>,
    /// `[value_ns, count]` for every distinct recorded value bucket.
    pub counts: Vec<[u64; 2]>,
}

impl HistogramData {
    fn of<T: Counter>(kind: &str, agent: Option<u32>, h: &Histogram<T>) -> Self {
        HistogramData {
            kind: kind.to_string(),
            agent,
            counts: h
                .iter_recorded()
                .map(|v| [v.value_iterated_to(), v.count_at_value().as_u64()])
                .collect(),
        }
    }

    /// Rebuilds a swarm or tick histogram.
    pub fn histogram(&self) -> Histogram<u64> {
        let mut h = histogram();
        for &[value, count] in &self.counts {
            h.saturating_record_n(value, count);
        }
        h
    }

    /// Rebuilds a per-agent histogram.
    pub fn agent_histogram(&self) -> AgentHistogram {
        let mut h = agent_histogram();
        for &[value, count] in &self.counts {
            h.saturating_record_n(value, u32::try_from(count).unwrap_or(u32::MAX));
        }
        h
    }
}

/// An empty histogram with the bounds every run uses.
pub fn empty_histogram() -> Histogram<u64> {
    histogram()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn export_rebuilds_the_same_histogram() {
        let mut rec = LatencyRecorder::new(&[4, 9]);
        let mut c = Command {
            measurement_published_ns: 1_000,
            woke_ns: 9_500,
            sent_ns: 30_000,
            ..Command::default()
        };
        rec.record_command(1, &c, 41_000);
        c.sent_ns = 2_000_000;
        rec.record_command(1, &c, 2_100_000);
        rec.record_tick(0, 12_000, 60_000);
        let data = rec.export();
        let loop9 = data
            .iter()
            .find(|d| d.kind == "control_loop" && d.agent == Some(9))
            .unwrap()
            .agent_histogram();
        assert_eq!(loop9.len(), 2);
        assert_eq!(loop9.max(), loop9.highest_equivalent(2_099_000));
        assert!(loop9.equivalent(loop9.min(), 40_000));
        let loop4 = data
            .iter()
            .find(|d| d.kind == "control_loop" && d.agent == Some(4))
            .unwrap();
        assert!(loop4.counts.is_empty());
        let jitter = data.iter().find(|d| d.kind == "release_jitter").unwrap();
        assert_eq!(jitter.histogram().len(), 1);
        assert_eq!(data.len(), 3 + 3 * 2 + 2);
        // The swarm's control loop holds both commands, at full resolution.
        let swarm = data
            .iter()
            .find(|d| d.kind == "control_loop" && d.agent.is_none())
            .unwrap()
            .histogram();
        assert_eq!(swarm.len(), 2);
        assert!(swarm.equivalent(swarm.max(), 2_099_000) && swarm.equivalent(swarm.min(), 40_000));
        assert!(swarm.highest_equivalent(2_099_000) - 2_099_000 < 2_099_000 / 1000);
    }
}
