//! The scenario file as written: TOML tables mapped one to one, unknown fields rejected.
//! Defaults live here; the rules live in `validate.rs`.

use crate::plan::PlanSpec;
use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioFile {
    pub name: String,
    #[serde(default)]
    pub description: String,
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
    /// When a tick's command acts on the world.
    #[serde(default)]
    pub actuation: Actuation,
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

/// `[sensing]`: range and the rigidity-maintenance thresholds (paper Sec. V-B).
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SensingSpec {
    /// Sensing range `lambda` (m): `(i, j)` is an edge iff `||p_ij|| <= lambda`.
    pub lambda: f64,
    /// Safety margin `delta_safe` (m): a reference farther than `lambda - delta_safe` is critical.
    pub delta_safe: f64,
    /// Leg length `eta` (m) of the rigidity-critical target's isosceles triangle.
    pub eta: f64,
    /// Collinearity margin `nu_safe` (degrees).
    pub nu_safe_deg: f64,
    /// Leave r-mode only once the references are closer than `R_crit - hysteresis` (m);
    /// 0 is the paper's rule.
    #[serde(default)]
    pub hysteresis: f64,
}

impl SensingSpec {
    /// `R_crit = lambda - delta_safe`.
    pub fn r_crit(&self) -> f64 {
        self.lambda - self.delta_safe
    }
}

/// `[gains]`: `K1 = kappa1 I`, `K2 = kappa2 I` of the nominal controller.
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Gains {
    pub kappa1: f64,
    pub kappa2: f64,
}

/// `[reach_cbf]`: reach time and alignment tolerance of the reach-CBF constraint.
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ReachCbfSpec {
    /// Reach time `tau` (s).
    pub tau: f64,
    /// Alignment tolerance `gamma` (degrees).
    pub gamma_deg: f64,
}

/// Which solver computes the QP's minimiser.
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum QpSolverKind {
    /// The interior-point solver Clarabel, built once and updated in place.
    #[default]
    Clarabel,
    /// The exact closed form: projection onto the half-space (and box, with input bounds).
    Projection,
}

/// `[controller]`: switches and numerical floors of the follower controller.
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerSpec {
    /// Switch to the rigidity-critical target when a reference link is at risk (paper eq. 15);
    /// off: always track the bearing-guided target.
    pub rigidity_maintenance: bool,
    pub qp_solver: QpSolverKind,
    /// Below this speed (m/s) the velocity has no direction: the reach-CBF waits, and a
    /// differential drive's `h(v)` is inverted with this speed instead.
    pub min_speed: f64,
    /// Below this distance (m) the target has no direction: the reach-CBF waits.
    pub min_target_distance: f64,
}

impl Default for ControllerSpec {
    fn default() -> Self {
        ControllerSpec {
            rigidity_maintenance: true,
            qp_solver: QpSolverKind::Clarabel,
            min_speed: 0.01,
            min_target_distance: 1e-3,
        }
    }
}

/// `[input_bounds]`: optional box bounds on the input, per dynamics (the paper's future work).
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct InputBounds {
    /// `|u_x|, |u_y| <= max_accel` (m/s^2).
    #[serde(default)]
    pub double_integrator: Option<DoubleIntegratorBounds>,
    /// `|a| <= max_accel` (m/s^2), `|omega| <= max_turn_rate` (rad/s).
    #[serde(default)]
    pub differential_drive: Option<DifferentialDriveBounds>,
}

#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct DoubleIntegratorBounds {
    pub max_accel: f64,
}

#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct DifferentialDriveBounds {
    pub max_accel: f64,
    pub max_turn_rate: f64,
}

/// `[leader_tracking]`: PD gains of the leaders' trajectory-tracking controller.
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct LeaderTracking {
    pub kp: f64,
    pub kv: f64,
}

impl Default for LeaderTracking {
    fn default() -> Self {
        LeaderTracking { kp: 4.0, kv: 4.0 }
    }
}

#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum Role {
    Leader,
    Follower,
}

#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum DynamicsKind {
    /// `p' = v, v' = u`.
    #[default]
    DoubleIntegrator,
    /// Unicycle: `v = beta (cos delta, sin delta)`, `beta' = a`, `delta' = omega`.
    DifferentialDrive,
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
    pub desired: [f64; 2],
    /// Start position minus desired position (m).
    #[serde(default)]
    pub initial_offset: [f64; 2],
    /// Start velocity (m/s); default: the plan's velocity at `t = 0`.
    #[serde(default)]
    pub initial_velocity: Option<[f64; 2]>,
    /// Followers only: pin the reference pair (agent ids) instead of assigning it.
    #[serde(default)]
    pub references: Option<[u32; 2]>,
}

/// `[[disturbances]]`: an additive velocity on `p'` of one agent during `[start, end)`.
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct DisturbanceSpec {
    pub agent: u32,
    pub start: f64,
    pub end: f64,
    pub velocity: [f64; 2],
}
