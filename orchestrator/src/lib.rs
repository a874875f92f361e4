//! The orchestrator: what users launch. This library holds the in-process simulator, the
//! report and the plots, so that tests and benchmarks use exactly what the binary runs.

pub mod bench;
pub mod chaos;
pub mod console;
pub mod cyclictest;
pub mod floor;
pub mod generate;
pub mod latency;
pub mod launch;
pub mod margin;
pub mod misses;
pub mod plots;
pub mod recorded;
pub mod remote;
pub mod replay;
pub mod report;
pub mod run_outputs;
pub mod runner;
pub mod sim;
pub mod soak;
pub mod supervise;
pub mod swarms;
