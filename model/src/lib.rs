//! The swarm's domain, shared by every crate and free of any runtime: scenario types and their
//! validation, the leaders' plan, bearing geometry and the sensing graph, the reference
//! assignment, input bounds and the wire messages. No IPC, clock, OS or process code lives here
//! (that is `swarm-runtime`), so the controller and the world build on this alone.

pub mod bounds;
pub mod geometry;
pub mod messages;
pub mod plan;
pub mod references;
pub mod rigidity;
pub mod scenario;
pub mod sensing;

pub use bounds::InputBox;
pub use geometry::Vec2;
pub use scenario::{Scenario, ScenarioError};
pub use sensing::{SensingGraph, SensingGrid, SensingRange};

/// The paper's case (iii), embedded so that the binaries run without a scenario argument.
pub const DEFAULT_SCENARIO: &str = include_str!("../../scenarios/paper-case-iii.toml");
/// Name under which [`DEFAULT_SCENARIO`] appears in messages.
pub const DEFAULT_SCENARIO_ORIGIN: &str = "<embedded paper-case-iii>";
