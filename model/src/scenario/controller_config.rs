//! The scenario-to-controller translation: what one agent's controller is built from, cut out
//! of a validated scenario.

use super::{Role, Scenario};
use swarm_types::config::{ControllerConfig, FollowerConfig, LeaderConfig, RoleConfig};

/// Why no controller configuration can be cut for an agent.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The scenario gives a follower no reference pair (it was not validated).
    #[error("agent {id} is a follower without references: the scenario was not validated")]
    NoReferences { id: u32 },
    /// No agent at this index.
    #[error("the scenario has no agent at index {index} ({agents} agents)")]
    NoAgent { index: usize, agents: usize },
}

impl Scenario {
    /// The controller configuration of the agent at `index` in `agents`.
    pub fn controller_config(&self, index: usize) -> Result<ControllerConfig, ConfigError> {
        let agent = self.agents.get(index).ok_or(ConfigError::NoAgent {
            index,
            agents: self.agents.len(),
        })?;
        let role = match agent.role {
            Role::Leader => RoleConfig::Leader(LeaderConfig {
                desired: agent.desired,
                tracking: self.leader_tracking,
                min_speed: self.controller.min_speed,
            }),
            Role::Follower => {
                let refs = agent
                    .references
                    .ok_or(ConfigError::NoReferences { id: agent.id })?;
                RoleConfig::Follower(FollowerConfig {
                    references: refs.ids,
                    desired_bearings: refs.desired_bearings,
                    sensing: self.sensing,
                    gains: self.gains,
                    reach_cbf: self.reach_cbf,
                    controller: self.controller,
                })
            }
        };
        Ok(ControllerConfig {
            id: agent.id,
            dynamics: agent.dynamics,
            dimension: self.controller_dimension(index),
            bounds: self.input_limit(index),
            plan: self.plan,
            role,
            safety: self.safety,
        })
    }
}
