//! What the swarm's crates share: scenario types and their validation, the leaders' plan,
//! bearing geometry, the reference assignment, the wire messages and the run's iceoryx2
//! services, clock and real-time setup.

pub mod clock;
pub mod geometry;
pub mod ipc;
pub mod messages;
pub mod plan;
pub mod realtime;
pub mod references;
pub mod scenario;
pub mod signals;

pub use geometry::Vec2;
pub use scenario::{Scenario, ScenarioError};

/// The paper's case (iii), embedded so that the binaries run without a scenario argument.
pub const DEFAULT_SCENARIO: &str = include_str!("../../scenarios/paper-case-iii.toml");
/// Name under which [`DEFAULT_SCENARIO`] appears in messages.
pub const DEFAULT_SCENARIO_ORIGIN: &str = "<embedded paper-case-iii>";
