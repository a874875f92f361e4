//! What a run's records mean: every miss charged to platform, runtime or controller, the
//! sensing margin the latency needs, the latency sets and their files, and the plots. Above
//! the contract, below the processes.

pub mod latency;
pub(crate) mod margin;
pub(crate) mod misses;
pub mod plots;
pub mod sweep_plot;
