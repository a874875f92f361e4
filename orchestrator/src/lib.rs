//! The orchestrator: what users launch, as a library that tests, benchmarks and programs of
//! your own use exactly as the binary does. Layers, each importing only those below it:
//! - [`contract`]: every report and file type;
//! - [`analysis`]: misses, margin, latency sets, plots;
//! - [`processes`]: launching, supervising, fault injection, the floor probe, the remote link;
//! - [`runner`]: a run of processes from start to report, and the bench and soak built on it;
//! - the commands, in the binary.
//!
//! Beside them, the in-process runs ([`sim`], [`replay`]), scenario generation ([`generate`],
//! [`swarms`]), terminal output ([`console`]) and the units of the command line ([`units`]).

pub mod analysis;
pub mod console;
pub mod contract;
pub mod generate;
pub mod processes;
pub mod replay;
pub mod runner;
pub mod sim;
pub mod swarms;
pub mod sweep;
pub mod units;
