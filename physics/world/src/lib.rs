//! The swarm's true world as a pure library: state in, state out. Dynamics, sensing, the command
//! checks and miss policy, swarm metrics and the recorder, and the one [`TickPipeline`] that the
//! in-process simulator and the physics process both run, with the agents behind a
//! [`CommandSource`]. No IPC, clock, OS or process code lives here.

pub mod commands;
pub mod dynamics;
pub mod metrics;
pub mod pipeline;
pub mod recorder;
pub mod timeseries;
pub mod timing;
pub mod world;

pub use commands::{Applied, CommandBook, Rejection};
pub use pipeline::{CommandSource, FrameSink, Inbox, Offer, OfferLog, Settled, TickPipeline};
pub use recorder::{Frame, Recorder, RunSummary};
pub use timeseries::{ColumnIndex, SeriesError, Thinned, TimeSeries};
pub use timing::TickTiming;
pub use world::World;
