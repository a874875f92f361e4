//! [`ControllerConfig`], everything one agent's controller is built from: its own parameters
//! and nothing of the other agents but its references' ids and desired bearings. `swarm-model`
//! cuts one out of a validated scenario.

pub use crate::parameters::*;

use crate::bounds::InputLimit;
use crate::geometry::Vec3;
use crate::plan::Plan;

/// A follower's parameters.
#[derive(Clone, Debug)]
pub struct FollowerConfig {
    /// Ids of the references `j1`, `j2`.
    pub references: [u32; 2],
    /// Desired bearings `g^d_ij1`, `g^d_ij2`, in the controller's space (`z = 0` for a planar
    /// one: a ground robot of a 3-D scenario gets the bearings' horizontal directions).
    pub desired_bearings: [Vec3; 2],
    pub sensing: SensingSpec,
    pub gains: Gains,
    pub reach_cbf: ReachCbfSpec,
    pub controller: ControllerSpec,
}

/// A leader's parameters.
#[derive(Clone, Debug)]
pub struct LeaderConfig {
    /// Desired position at `t = 0`; the plan moves it.
    pub desired: Vec3,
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
    /// The space the controller works in: the plane for planar robots and planar scenarios
    /// (it reads the first two components of every vector), space otherwise.
    pub dimension: Dimension,
    /// The input's limit, in three components (a planar controller takes the first two).
    pub bounds: Option<InputLimit<3>>,
    /// The formation's plan, known to every agent.
    pub plan: Plan,
    pub role: RoleConfig,
    /// Collision avoidance between robots, when the scenario asks for it.
    pub safety: Option<SafetySpec>,
}
