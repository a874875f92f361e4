//! [`ControllerConfig`], everything one agent's controller is built from: its own parameters
//! and nothing of the other agents but its references' ids and desired bearings. `swarm-model`
//! cuts one out of a validated scenario.

pub use crate::parameters::*;

use crate::bounds::InputLimit;
use crate::geometry::Vec2;
use crate::plan::Plan;

/// A follower's parameters.
#[derive(Clone, Debug)]
pub struct FollowerConfig {
    /// Ids of the references `j1`, `j2`.
    pub references: [u32; 2],
    /// Desired bearings `g^d_ij1`, `g^d_ij2`.
    pub desired_bearings: [Vec2; 2],
    pub sensing: SensingSpec,
    pub gains: Gains,
    pub reach_cbf: ReachCbfSpec,
    pub controller: ControllerSpec,
}

/// A leader's parameters.
#[derive(Clone, Debug)]
pub struct LeaderConfig {
    /// Desired position at `t = 0`; the plan moves it.
    pub desired: Vec2,
    pub tracking: LeaderTracking,
    pub min_speed: f64,
}

#[derive(Clone, Debug)]
pub enum RoleConfig {
    Leader(LeaderConfig),
    Follower(FollowerConfig),
}

/// Everything one agent's controller is built from.
#[derive(Clone, Debug)]
pub struct ControllerConfig {
    pub id: u32,
    pub dynamics: DynamicsKind,
    pub bounds: Option<InputLimit>,
    /// The formation's plan, known to every agent.
    pub plan: Plan,
    pub role: RoleConfig,
}
