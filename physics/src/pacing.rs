//! How the physics loop paces its ticks, and what it counts of itself: the values a run is
//! configured with and reports, apart from the loop that uses them.

use swarm_model::scenario::Actuation;

/// How ticks are paced.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Pacing {
    /// Wall-clock ticks at the scenario's rate; commands count only until the deadline.
    Realtime {
        /// After the scheduled release.
        deadline_ns: u64,
        /// Sleep until this long before each release, then spin to it: the timer's wake-up
        /// lateness is spent before the release instead of after, at the cost of a core busy
        /// that long every period (0: sleep to the release itself).
        #[serde(default, skip_serializing_if = "is_zero")]
        spin_ns: u64,
    },
    /// Every tick waits for every command, as fast as the processes allow. An agent that does
    /// not answer within `timeout_ns` misses the tick.
    Lockstep { timeout_ns: u64 },
}

fn is_zero(v: &u64) -> bool {
    *v == 0
}

/// How long a lockstep tick waits for a silent agent by default (ms).
pub const DEFAULT_LOCKSTEP_TIMEOUT_MS: u64 = 2000;

impl Pacing {
    /// The pacing a run asks for: lockstep with its per-tick timeout, or real time with its
    /// deadline after the release. The deadline defaults to half the period when a command acts
    /// on the tick it answers, and to the whole period, the next release, when it acts on the
    /// next tick (time-triggered).
    pub fn new(
        lockstep: bool,
        deadline_us: Option<u64>,
        spin_us: u64,
        lockstep_timeout_ms: u64,
        period_ns: u64,
        actuation: Actuation,
    ) -> Pacing {
        if lockstep {
            Pacing::Lockstep {
                timeout_ns: lockstep_timeout_ms.saturating_mul(1_000_000),
            }
        } else {
            Pacing::Realtime {
                deadline_ns: deadline_us.map_or(
                    match actuation {
                        Actuation::AtSample => period_ns / 2,
                        Actuation::NextTick => period_ns,
                    },
                    |us| us.saturating_mul(1000),
                ),
                spin_ns: spin_us.saturating_mul(1000),
            }
        }
    }
}

/// Counters of the loop itself.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LoopCounts {
    pub ticks: u64,
    /// Ticks that started after the next tick's scheduled release.
    pub overruns: u64,
    /// iceoryx2 loan, send, receive or notify calls that failed.
    pub ipc_errors: u64,
    /// Commands found in their ports at the deadline with no notification read for them
    /// (it came as the wait ended, or its wake-up never did; accepted, not missed).
    #[serde(default)]
    pub unnotified_commands: u64,
    /// Ticks the recorder could not take (real-time mode, recorder behind).
    pub frames_dropped: u64,
    /// Times physics itself woke a period or more after a release (descheduled, stopped):
    /// the ticks it could not serve were coasted, not charged to any agent.
    #[serde(default)]
    pub stalls: u64,
    #[serde(default)]
    pub stalled_ticks: u64,
    /// The longest stall (ns).
    #[serde(default)]
    pub max_stall_ns: u64,
    /// Ticks on which at least one agent missed its deadline.
    #[serde(default)]
    pub ticks_with_misses: u64,
    /// Missed agent-ticks whose record the `misses.csv` writer could not take (they are
    /// counted as misses, but cannot be explained).
    #[serde(default)]
    pub miss_records_dropped: u64,
    /// Control-loop timestamps the latency histograms' queue could not take (its binning
    /// thread starved): the histograms hold every other value.
    #[serde(default)]
    pub latency_stamps_dropped: u64,
}
