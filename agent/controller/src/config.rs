//! What one agent's controller needs to know, cut out of a validated scenario: its own
//! parameters and nothing of the other agents but its references' ids and desired bearings.

use crate::ControllerError;
use swarm_model::plan::Plan;
use swarm_model::scenario::{
    ControllerSpec, DynamicsKind, Gains, LeaderTracking, ReachCbfSpec, Role, Scenario, SensingSpec,
};
use swarm_model::{InputBox, Vec2};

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
    pub fn from_scenario(
        scenario: &Scenario,
        index: usize,
    ) -> Result<ControllerConfig, ControllerError> {
        let agent = scenario.agents.get(index).ok_or(ControllerError::NoAgent {
            index,
            agents: scenario.agents.len(),
        })?;
        let role = match agent.role {
            Role::Leader => RoleConfig::Leader(LeaderConfig {
                desired: agent.desired,
                tracking: scenario.leader_tracking,
                min_speed: scenario.controller.min_speed,
            }),
            Role::Follower => {
                let refs = agent
                    .references
                    .ok_or(ControllerError::NoReferences { id: agent.id })?;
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
        Ok(ControllerConfig {
            id: agent.id,
            dynamics: agent.dynamics,
            bounds: InputBox::for_dynamics(&scenario.input_bounds, agent.dynamics),
            plan: scenario.plan.clone(),
            role,
        })
    }
}
