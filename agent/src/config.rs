//! What one agent's controller needs to know, cut out of a validated scenario: its own
//! parameters and nothing of the other agents but its references' ids and desired bearings.

use swarm_model::plan::Plan;
use swarm_model::scenario::{
    ControllerSpec, DynamicsKind, Gains, InputBounds, LeaderTracking, ReachCbfSpec, Role, Scenario,
    SensingSpec,
};
use swarm_model::Vec2;

/// Box bounds on the input `u`, component-wise `lower <= u <= upper`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct InputBox {
    pub lower: Vec2,
    pub upper: Vec2,
}

impl InputBox {
    /// The bounds that apply to `dynamics`, if the scenario sets any.
    pub fn for_dynamics(bounds: &InputBounds, dynamics: DynamicsKind) -> Option<InputBox> {
        let symmetric = |x: f64, y: f64| InputBox {
            lower: Vec2::new(-x, -y),
            upper: Vec2::new(x, y),
        };
        match dynamics {
            DynamicsKind::DoubleIntegrator => bounds
                .double_integrator
                .map(|b| symmetric(b.max_accel, b.max_accel)),
            DynamicsKind::DifferentialDrive => bounds
                .differential_drive
                .map(|b| symmetric(b.max_accel, b.max_turn_rate)),
        }
    }

    pub fn clamp(&self, u: Vec2) -> Vec2 {
        Vec2::new(
            u.x.clamp(self.lower.x, self.upper.x),
            u.y.clamp(self.lower.y, self.upper.y),
        )
    }
}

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
    pub bounds: Option<InputBox>,
    /// The formation's plan, known to every agent.
    pub plan: Plan,
    pub role: RoleConfig,
}

impl ControllerConfig {
    /// The configuration of the agent at `index` in `scenario.agents`.
    pub fn from_scenario(scenario: &Scenario, index: usize) -> ControllerConfig {
        let agent = &scenario.agents[index];
        let role = match agent.role {
            Role::Leader => RoleConfig::Leader(LeaderConfig {
                desired: agent.desired,
                tracking: scenario.leader_tracking,
                min_speed: scenario.controller.min_speed,
            }),
            Role::Follower => {
                let refs = agent
                    .references
                    .expect("a validated scenario assigns every follower its references");
                RoleConfig::Follower(FollowerConfig {
                    references: refs.ids,
                    desired_bearings: refs.desired_bearings,
                    sensing: scenario.sensing,
                    gains: scenario.gains,
                    reach_cbf: scenario.reach_cbf,
                    controller: scenario.controller,
                })
            }
        };
        ControllerConfig {
            id: agent.id,
            dynamics: agent.dynamics,
            bounds: InputBox::for_dynamics(&scenario.input_bounds, agent.dynamics),
            plan: scenario.plan.clone(),
            role,
        }
    }
}
