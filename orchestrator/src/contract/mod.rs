//! The bottom layer: every type the orchestrator writes to a file or reads back (the reports,
//! their sections and rows) and the values they are made of. It imports nothing of the layers
//! above (analysis, processes, the runner, the commands), so a reader of `report.json` needs
//! nothing else.

pub mod bench;
pub mod cyclictest;
pub mod ending;
pub mod floor;
pub mod latency;
pub mod margin;
pub mod misses;
pub mod process;
pub mod remote;
pub mod report;
pub mod restart;
pub mod soak;
