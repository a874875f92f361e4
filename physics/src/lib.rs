//! The physical side of the swarm: true dynamics, sensing, and the measures and records of a
//! run. The physics process (issue 3) and the in-process simulator both step this [`World`].

pub mod dynamics;
pub mod metrics;
pub mod recorder;
pub mod runtime;
pub mod world;

pub use recorder::{Frame, Recorder, RunSummary, TickTiming, TimeSeries};
pub use world::World;
