//! The platform floor a run measured on its cores: the late wake-ups of each core's probe and the stalls it saw.

use hdrhistogram::Histogram;
use swarm_runtime::realtime::RealtimeReport;

/// Wake-ups per tick period. Once a period would see a stall shorter than a period only when
/// one of its deadlines falls inside it, and this VM's stalls of 0.5-2 ms came at a phase the
/// probe's deadlines often missed: in one 10-minute run the agents of a core woke 1-5 ms late
/// while its probe, once a period, saw nothing. Four times a period sees every stall longer than
/// a quarter period, for a few microseconds of a core per wake-up.
pub const SAMPLES_PER_PERIOD: u64 = 4;

/// A wake-up this late marks a stall: above the floor's usual lateness here (p50 40-50 us,
/// p99 about 200 us), below half the smallest stage a miss is charged to at 1 kHz (125 us).
pub const STALL_MIN_NS: u64 = 100_000;

/// A stretch of time a core did not run the probe when it should have.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Stall {
    pub start_ns: u64,
    pub end_ns: u64,
}

/// What one core's probe measured.
pub struct CoreFloor {
    pub core: usize,
    /// Lateness of every wake-up while the loop ran (ns).
    pub lateness: Histogram<u64>,
    /// How the probe's own pinning and priority went.
    pub settings: RealtimeReport,
    /// Every stall while the loop ran, in time order (the first [`MAX_STALLS`]).
    pub stalls: Vec<Stall>,
    /// Stalls beyond those kept.
    pub stalls_not_kept: u64,
}
