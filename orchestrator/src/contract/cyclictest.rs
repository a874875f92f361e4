//! cyclictest's figures as `bench.json` keeps them.

use serde::{Deserialize, Serialize};

/// What cyclictest measured on one core (us).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CyclictestCore {
    pub core: usize,
    /// Wake-ups binned, and those beyond the histogram's range (above 100 ms).
    pub count: u64,
    pub overflows: u64,
    pub p50_us: u64,
    pub p99_us: u64,
    pub p99_9_us: u64,
    pub max_us: u64,
    /// Wake-ups later than the run's deadline.
    pub later_than_deadline: u64,
}

/// A cyclictest run and its figures.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CyclictestReport {
    /// The command line, to run it again by hand.
    pub command: String,
    pub deadline_us: u64,
    pub cores: Vec<CyclictestCore>,
    /// Wake-ups later than the deadline over all cores, as a share of all of them.
    pub late_fraction: f64,
}
