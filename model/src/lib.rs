//! The swarm's domain, shared by every crate and free of any runtime: scenario types and their
//! validation, the leaders' plan, bearing geometry and the sensing graph, the reference
//! assignment, input bounds and the wire messages (these last two, with the controller's parameters, from
//! `swarm-types`, re-exported here). No IPC, clock, OS or process code lives here
//! (that is `swarm-runtime`), so the controller and the world build on this alone.

pub mod errors;
mod exact;
pub mod geometry;
pub mod obstacles;
pub mod plan;
pub mod references;
pub mod rigidity;
pub mod scenario;
pub mod sensing;

pub use geometry::{Dimension, Vec2, Vec3};
pub use scenario::{Scenario, ScenarioError};
pub use sensing::{SensingGraph, SensingGrid, SensingRange};
pub use swarm_types::{bounds, messages, InputBox, InputLimit, LimitKind};

/// The paper's case (iii), embedded so that the binaries run without a scenario argument.
pub const DEFAULT_SCENARIO: &str = include_str!("../../scenarios/paper-case-iii.toml");
/// Name under which [`DEFAULT_SCENARIO`] appears in messages.
pub const DEFAULT_SCENARIO_ORIGIN: &str = "<embedded paper-case-iii>";
