//! Scenarios: parsed from TOML (`spec`), checked against every assumption of the paper
//! (`validate`), and resolved into the form the runtime uses ([`Scenario`]).

mod controller_config;
mod spec;
mod validate;

pub use controller_config::ConfigError;
pub use spec::*;

use crate::geometry::Vec3;
use crate::obstacles::Obstacle;
use crate::plan::Plan;
use std::fmt;
use swarm_types::InputLimit;

/// One broken rule: which field, what it holds, and what it should satisfy.
#[derive(Clone, Debug, PartialEq)]
pub struct Violation {
    pub field: String,
    pub value: String,
    pub rule: String,
}

impl fmt::Display for Violation {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} = {}: {}", self.field, self.value, self.rule)
    }
}

/// Why a scenario cannot run.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// The file could not be read.
    #[error("cannot read scenario {path}: {source}")]
    Io {
        path: String,
        source: std::io::Error,
    },
    /// Not valid TOML, a field of the wrong type, a missing or unknown field. The source (and
    /// `message`, its text) carries the line and column.
    #[error("scenario {origin} does not parse")]
    Parse {
        origin: String,
        message: String,
        #[source]
        source: Box<toml::de::Error>,
    },
    /// A run's hand-over copy of its scenario (JSON, written by the orchestrator) does not
    /// parse: the run's own files are damaged.
    #[error("the run's copy of scenario {origin} does not parse: {message}")]
    HandOver { origin: String, message: String },
    /// Parsed, but breaks one or more rules; every violation is listed.
    #[error("scenario {origin} is invalid ({} problem{}):\n{}", .violations.len(),
        if .violations.len() == 1 { "" } else { "s" },
        .violations.iter().map(|v| format!("  - {v}")).collect::<Vec<_>>().join("\n"))]
    Invalid {
        origin: String,
        violations: Vec<Violation>,
    },
}

/// A follower's reference pair, resolved.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct References {
    /// Agent ids of `j1`, `j2`.
    pub ids: [u32; 2],
    /// Agent indices of `j1`, `j2`.
    pub indices: [usize; 2],
    /// Level in the leader-rooted assignment (leaders are 0).
    pub level: u32,
    /// Desired bearings `g^d_ij1`, `g^d_ij2`.
    pub desired_bearings: [Vec3; 2],
    /// Whether the scenario pinned the pair rather than the assignment choosing it.
    pub pinned: bool,
}

/// One agent, resolved.
#[derive(Clone, Debug, PartialEq)]
pub struct Agent {
    pub id: u32,
    pub role: Role,
    pub dynamics: DynamicsKind,
    /// Desired position at `t = 0`.
    pub desired: Vec3,
    pub initial_position: Vec3,
    pub initial_velocity: Vec3,
    /// Followers only.
    pub references: Option<References>,
}

impl Agent {
    pub fn is_leader(&self) -> bool {
        self.role == Role::Leader
    }
}

/// An additive velocity on `p'` of one agent during `[start, end)`, resolved.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Disturbance {
    /// The agent's id.
    pub agent: u32,
    pub start: f64,
    pub end: f64,
    pub velocity: Vec3,
}

/// A validated scenario. Agents are sorted by id; an agent's index is its place in `agents`.
/// Every vector is in space; a planar scenario's have `z = 0`.
#[derive(Clone, Debug)]
pub struct Scenario {
    pub name: String,
    pub description: String,
    pub dimension: Dimension,
    pub simulation: SimulationSpec,
    pub sensing: SensingSpec,
    pub gains: Gains,
    pub reach_cbf: ReachCbfSpec,
    pub controller: ControllerSpec,
    pub input_bounds: InputBounds,
    pub leader_tracking: LeaderTracking,
    pub plan: Plan,
    pub agents: Vec<Agent>,
    pub disturbances: Vec<Disturbance>,
    pub safety: Option<SafetySpec>,
    pub obstacles: Vec<Obstacle>,
}

impl Scenario {
    /// Parses and validates scenario text; `origin` names it in messages.
    pub fn from_toml(text: &str, origin: &str) -> Result<Scenario, ScenarioError> {
        Self::parse(text, origin, validate::Checks::All)
    }

    /// [`Scenario::from_toml`] for text that was validated in full before it was handed over
    /// (the run's processes read the file the orchestrator validated): the same scenario, with
    /// every rule checked again but the numerical rigidity of the desired formation, whose two
    /// sparse factorizations are most of the time a large swarm's validation takes and which
    /// only accept or refuse.
    pub fn from_validated_toml(text: &str, origin: &str) -> Result<Scenario, ScenarioError> {
        Self::parse(text, origin, validate::Checks::AllButRigidity)
    }

    /// A scenario file the orchestrator validated in full, as its parsed tables (the hand-over
    /// copy a run's processes read, [`Scenario::from_validated_toml`] otherwise).
    pub fn from_validated_file(
        file: ScenarioFile,
        origin: &str,
    ) -> Result<Scenario, ScenarioError> {
        validate::resolve(file, validate::Checks::AllButRigidity).map_err(|violations| {
            ScenarioError::Invalid {
                origin: origin.to_string(),
                violations,
            }
        })
    }

    fn parse(
        text: &str,
        origin: &str,
        checks: validate::Checks,
    ) -> Result<Scenario, ScenarioError> {
        let file: ScenarioFile = toml::from_str(text).map_err(|source| ScenarioError::Parse {
            origin: origin.to_string(),
            message: source.to_string().trim_end().to_string(),
            source: Box::new(source),
        })?;
        validate::resolve(file, checks).map_err(|violations| ScenarioError::Invalid {
            origin: origin.to_string(),
            violations,
        })
    }

    /// Number of integration steps in the mission.
    pub fn steps(&self) -> u64 {
        (self.simulation.duration / self.simulation.dt).round() as u64
    }

    /// The tick period `dt` in nanoseconds, as every clock of the runtime counts it.
    pub fn period_ns(&self) -> u64 {
        (self.simulation.dt * 1e9).round() as u64
    }

    /// Steps in one second of mission time (at least 1): how often the runtime flushes and
    /// reports.
    pub fn ticks_per_second(&self) -> u64 {
        ((1.0 / self.simulation.dt).round() as u64).max(1)
    }

    /// Steps between rows of the time series.
    pub fn record_every(&self) -> u64 {
        self.simulation.record_every()
    }

    /// Steps between evaluations of the rigidity monitor: a whole multiple of
    /// [`Scenario::record_every`], so every evaluation falls on a row.
    pub fn rigidity_every(&self) -> u64 {
        let every = self.record_every();
        let rows = self
            .simulation
            .rigidity_period
            .map_or(1.0, |p| (p / (every as f64 * self.simulation.dt)).round());
        every * (rows as u64).max(1)
    }

    /// The index of agent `id` (agents are sorted by id).
    pub fn index_of(&self, id: u32) -> Option<usize> {
        self.agents.binary_search_by_key(&id, |a| a.id).ok()
    }

    /// Indices of the followers, in id order.
    pub fn follower_indices(&self) -> Vec<usize> {
        (0..self.agents.len())
            .filter(|&i| !self.agents[i].is_leader())
            .collect()
    }

    /// Desired positions at `t = 0`, by agent index.
    pub fn desired_positions(&self) -> Vec<Vec3> {
        self.agents.iter().map(|a| a.desired).collect()
    }

    /// Agent `index`'s input limit, if the scenario bounds its dynamics: the one its controller
    /// keeps to, physics admits commands by and the recorder counts against.
    pub fn input_limit(&self, index: usize) -> Option<InputLimit<3>> {
        let agent = self.agents.get(index)?;
        InputLimit::for_dynamics(&self.input_bounds, agent.dynamics)
    }

    /// [`Scenario::input_limit`] of every agent, by index.
    pub fn input_limits(&self) -> Vec<Option<InputLimit<3>>> {
        (0..self.agents.len())
            .map(|i| self.input_limit(i))
            .collect()
    }

    /// The space agent `index`'s controller works in: the scenario's, but the plane for a ground
    /// robot (a differential drive) of a scenario in space, which drives in the horizontal plane.
    pub fn controller_dimension(&self, index: usize) -> Dimension {
        match self.agents.get(index) {
            Some(a) if !validate::is_planar(a.dynamics, self.dimension) => Dimension::Space,
            _ => Dimension::Plane,
        }
    }

    /// Agent ids, by index.
    pub fn ids(&self) -> Vec<u32> {
        self.agents.iter().map(|a| a.id).collect()
    }
}
