//! The physics process's library: the world's [`swarm_world::TickPipeline`] paced at the
//! scenario's rate ([`physics_loop`]) with the agent processes as its iceoryx2 command source
//! ([`source`]), the run's services ([`ports`]), the latency histograms ([`latency`]),
//! recording and live telemetry on a recorder thread ([`recording`], [`telemetry`]) and the
//! result it leaves for the orchestrator ([`result`]).

pub mod latency;
pub mod liveness;
pub mod misses;
pub mod pacing;
pub mod physics_loop;
pub mod ports;
pub mod recording;
pub mod result;
pub mod source;
pub mod telemetry;

pub use pacing::{LoopCounts, Pacing, DEFAULT_LOCKSTEP_TIMEOUT_MS};
pub use physics_loop::{Finished, PhysicsLoop};
pub use result::{PhysicsResult, RunStatus};
