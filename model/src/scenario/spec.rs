//! The scenario file as written: TOML tables mapped one to one, unknown fields rejected.
//! Defaults live here; the rules live in `validate.rs`.

use crate::exact;
use crate::plan::PlanSpec;
use serde::{Deserialize, Serialize};
pub use swarm_types::config::{
    BoundShape, ControllerSpec, DifferentialDriveBounds, Dimension, DoubleIntegratorBounds,
    DynamicsKind, Gains, InputBounds, LeaderTracking, QpSolverKind, QuadrotorBounds, ReachCbfSpec,
    SafetySpec, SensingSpec,
};

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioFile {
    pub name: String,
    #[serde(default)]
    pub description: String,
    /// 2 (the plane, the default) or 3 (space, `z` up): the length of every vector below.
    #[serde(default)]
    pub dimension: Dimension,
    pub simulation: SimulationSpec,
    pub sensing: SensingSpec,
    pub gains: Gains,
    pub reach_cbf: ReachCbfSpec,
    #[serde(default)]
    pub controller: ControllerSpec,
    #[serde(default)]
    pub input_bounds: Option<InputBounds>,
    #[serde(default)]
    pub leader_tracking: LeaderTracking,
    pub plan: PlanSpec,
    pub agents: Vec<AgentSpec>,
    #[serde(default)]
    pub disturbances: Vec<DisturbanceSpec>,
    /// Collision avoidance between robots; off without the table.
    #[serde(default)]
    pub safety: Option<SafetySpec>,
    /// Static obstacles, sensed by robots in range.
    #[serde(default)]
    pub obstacles: Vec<ObstacleSpec>,
}

/// `[[obstacles]]`: one static obstacle, `kind` naming its shape.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum ObstacleSpec {
    /// In space: `centre = [x, y, z]`, `radius` (m).
    Sphere { centre: Vec<f64>, radius: f64 },
    /// In the plane: `centre = [x, y]`, `radius` (m).
    Disc { centre: Vec<f64>, radius: f64 },
    /// In space, vertical and of unbounded height: `centre = [x, y]`, `radius` (m).
    Cylinder { centre: Vec<f64>, radius: f64 },
    /// Axis-aligned, either dimension: `min` and `max` corners (m).
    Box { min: Vec<f64>, max: Vec<f64> },
}

/// `[simulation]`: integration step and length of the mission.
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SimulationSpec {
    /// Integration and control step (s).
    pub dt: f64,
    /// Mission length (s).
    pub duration: f64,
    /// Time between rows of the time series (s); default 10 ms (or `dt` if larger).
    #[serde(default)]
    pub record_period: Option<f64>,
    /// Time between evaluations of the rigidity monitor (s), a whole multiple of the record
    /// period; default: the record period (every row). Rows between evaluations hold the last
    /// one. A large swarm's `B_ff` costs milliseconds to factor (tens at 4 096 agents), so its
    /// real-time runs measure the margin less often than they record the states.
    #[serde(default)]
    pub rigidity_period: Option<f64>,
    /// When a tick's command acts on the world.
    #[serde(default)]
    pub actuation: Actuation,
}

impl SimulationSpec {
    /// Steps between rows of the time series: the record period in whole steps, at least one.
    pub fn record_every(&self) -> u64 {
        let period = self.record_period.unwrap_or(0.01);
        ((period / self.dt).round() as u64).max(1)
    }
}

/// When the command answering tick `k`'s measurement acts on the world.
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum Actuation {
    /// Over `[t_k, t_k+1)`, as if computed the instant tick `k` was sensed: the paper's
    /// sampled-data reading. In real time a command counts only until the deadline within
    /// the period.
    #[default]
    AtSample,
    /// Over `[t_k+1, t_k+2)`: logical execution time, as time-triggered embedded control runs.
    /// The controller gets the whole period, and the world sees the same one-tick input
    /// delay in the simulator, in lockstep and in real time.
    NextTick,
}

impl Actuation {
    /// The name a scenario file and the command line use.
    pub fn name(self) -> &'static str {
        match self {
            Actuation::AtSample => "at-sample",
            Actuation::NextTick => "next-tick",
        }
    }

    /// Ticks between a command's measurement and the first tick it acts on.
    pub fn delay_ticks(self) -> u64 {
        match self {
            Actuation::AtSample => 0,
            Actuation::NextTick => 1,
        }
    }
}

#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum Role {
    Leader,
    Follower,
}

/// `[[agents]]`: one robot.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct AgentSpec {
    pub id: u32,
    pub role: Role,
    #[serde(default)]
    pub dynamics: DynamicsKind,
    /// Desired position at `t = 0` (m).
    pub desired: Vec<f64>,
    /// Start position minus desired position (m); default zero.
    #[serde(default)]
    pub initial_offset: Option<Vec<f64>>,
    /// Start velocity (m/s); default: the plan's velocity at `t = 0`.
    #[serde(default)]
    pub initial_velocity: Option<Vec<f64>>,
    /// Followers only: pin the reference pair (agent ids) instead of assigning it.
    #[serde(default, deserialize_with = "exact::option")]
    pub references: Option<[u32; 2]>,
}

/// `[[disturbances]]`: an additive velocity on `p'` of one agent during `[start, end)`.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct DisturbanceSpec {
    pub agent: u32,
    pub start: f64,
    pub end: f64,
    pub velocity: Vec<f64>,
}
