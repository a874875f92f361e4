//! The scenario tables a controller reads, deserialisable from scenario files with the `serde`
//! feature.

/// The dimension of a scenario's space, or of the space one controller works in.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "serde", derive(serde::Deserialize, serde::Serialize))]
#[cfg_attr(feature = "serde", serde(try_from = "u32", into = "u32"))]
pub enum Dimension {
    /// The plane: every vector has two components (the paper's setting).
    #[default]
    Plane,
    /// Space: three components, `z` up.
    Space,
}

impl Dimension {
    /// How many components a vector has.
    pub const fn components(self) -> usize {
        match self {
            Dimension::Plane => 2,
            Dimension::Space => 3,
        }
    }
}

impl From<Dimension> for u32 {
    fn from(d: Dimension) -> u32 {
        d.components() as u32
    }
}

/// A dimension other than 2 or 3.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct UnsupportedDimension(pub u32);

impl core::fmt::Display for UnsupportedDimension {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(
            f,
            "dimension = {}: must be 2 (the plane) or 3 (space)",
            self.0
        )
    }
}

impl TryFrom<u32> for Dimension {
    type Error = UnsupportedDimension;
    fn try_from(n: u32) -> Result<Dimension, UnsupportedDimension> {
        match n {
            2 => Ok(Dimension::Plane),
            3 => Ok(Dimension::Space),
            other => Err(UnsupportedDimension(other)),
        }
    }
}

/// `[sensing]`: range and the rigidity-maintenance thresholds (paper Sec. V-B).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Deserialize, serde::Serialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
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
    #[cfg_attr(feature = "serde", serde(default))]
    pub hysteresis: f64,
}

impl SensingSpec {
    /// `R_crit = lambda - delta_safe`.
    pub fn r_crit(&self) -> f64 {
        self.lambda - self.delta_safe
    }
}

/// `[gains]`: `K1 = kappa1 I`, `K2 = kappa2 I` of the nominal controller.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Deserialize, serde::Serialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub struct Gains {
    pub kappa1: f64,
    pub kappa2: f64,
}

/// `[reach_cbf]`: reach time and alignment tolerance of the reach-CBF constraint.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Deserialize, serde::Serialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub struct ReachCbfSpec {
    /// Reach time `tau` (s).
    pub tau: f64,
    /// Alignment tolerance `gamma` (degrees).
    pub gamma_deg: f64,
}

/// Which solver computes the QP's minimiser.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Deserialize, serde::Serialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "kebab-case"))]
pub enum QpSolverKind {
    /// The interior-point solver Clarabel, built once and updated in place.
    #[default]
    Clarabel,
    /// The exact closed form: projection onto the half-space (and box, with input bounds).
    Projection,
}

/// `[controller]`: switches and numerical floors of the follower controller.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Deserialize, serde::Serialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields, default))]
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

/// `[safety]`: collision avoidance between robots, one barrier per sensed pair (off without the
/// table). Each robot keeps its share of `|p_i - p_j| >= 2 agent_radius` from its relative
/// measurements, counting on every robot to brake at `braking_accel`.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Deserialize, serde::Serialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub struct SafetySpec {
    /// Each robot's radius `r` (m).
    pub agent_radius: f64,
    /// The deceleration (m/s^2) every robot delivers in any direction within its input limit.
    pub braking_accel: f64,
    /// `gamma` of the barrier's class-K term `gamma h^3` (s/m^2): larger acts later.
    #[cfg_attr(feature = "serde", serde(default = "SafetySpec::default_gamma"))]
    pub gamma: f64,
    /// The reach-CBF slack's cost per m/s^2 given up (an exact penalty: a reach constraint that
    /// safety and the limit allow is kept whenever its multiplier is below this).
    #[cfg_attr(
        feature = "serde",
        serde(default = "SafetySpec::default_relaxation_weight")
    )]
    pub relaxation_weight: f64,
    /// How far beyond the radius the barriers hold robots (m; default 5 % of the radius): the
    /// barrier is written for continuous time, and a controller sampled every `dt` drifts past
    /// its zero by up to about a millimetre where robots squeeze past obstacles.
    #[cfg_attr(feature = "serde", serde(default))]
    pub margin: Option<f64>,
}

impl SafetySpec {
    pub const fn default_gamma() -> f64 {
        1.0
    }

    pub const fn default_relaxation_weight() -> f64 {
        1.0e3
    }

    /// The margin the barriers keep beyond the radius.
    pub fn margin(&self) -> f64 {
        self.margin.unwrap_or(0.05 * self.agent_radius)
    }
}

/// `[input_bounds]`: optional bounds on the input, per dynamics (the paper's future work).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Deserialize, serde::Serialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub struct InputBounds {
    /// `|u| <= max_accel` (m/s^2), or per axis with `shape = "box"`.
    #[cfg_attr(feature = "serde", serde(default))]
    pub double_integrator: Option<DoubleIntegratorBounds>,
    /// `|a| <= max_accel` (m/s^2), `|omega| <= max_turn_rate` (rad/s).
    #[cfg_attr(feature = "serde", serde(default))]
    pub differential_drive: Option<DifferentialDriveBounds>,
    /// A quadrotor's thrust and tilt.
    #[cfg_attr(feature = "serde", serde(default))]
    pub quadrotor: Option<QuadrotorBounds>,
}

/// Standard gravity (m/s^2), along `-z`.
pub const GRAVITY: f64 = 9.81;

/// A quadrotor as a point mass: its command is the acceleration `u`, and the thrust it takes,
/// `f = m (u + g e_z)`, must satisfy `|f| <= max_thrust`, `f_z >= min_thrust` and a tilt of `f`
/// from the vertical of at most `max_tilt_deg`.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Deserialize, serde::Serialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub struct QuadrotorBounds {
    /// kg.
    pub mass: f64,
    /// N; more than the hover thrust `m g`.
    pub max_thrust: f64,
    /// N, on the vertical part of the thrust; below the hover thrust.
    #[cfg_attr(feature = "serde", serde(default))]
    pub min_thrust: f64,
    /// Degrees, in (0, 90).
    pub max_tilt_deg: f64,
}

#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Deserialize, serde::Serialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub struct DoubleIntegratorBounds {
    pub max_accel: f64,
    #[cfg_attr(feature = "serde", serde(default))]
    pub shape: BoundShape,
}

/// How `max_accel` bounds a double integrator's acceleration.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Deserialize, serde::Serialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "kebab-case"))]
pub enum BoundShape {
    /// `|u| <= max_accel`: the same bound in every frame, so a rotated scenario is the same
    /// problem rotated.
    #[default]
    Norm,
    /// `|u_x|, |u_y| <= max_accel`: per axis of the scenario's frame, so rotating a scenario
    /// changes what its robots may do (up to `sqrt(2) max_accel` along the diagonals).
    Box,
}

impl BoundShape {
    /// The name a scenario file uses.
    pub fn name(self) -> &'static str {
        match self {
            BoundShape::Norm => "norm",
            BoundShape::Box => "box",
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Deserialize, serde::Serialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub struct DifferentialDriveBounds {
    pub max_accel: f64,
    pub max_turn_rate: f64,
}

/// `[leader_tracking]`: PD gains of the leaders' trajectory-tracking controller.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Deserialize, serde::Serialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields, default))]
pub struct LeaderTracking {
    pub kp: f64,
    pub kv: f64,
}

impl Default for LeaderTracking {
    fn default() -> Self {
        LeaderTracking { kp: 4.0, kv: 4.0 }
    }
}

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Deserialize, serde::Serialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "kebab-case"))]
pub enum DynamicsKind {
    /// `p' = v, v' = u`.
    #[default]
    DoubleIntegrator,
    /// Unicycle: `v = beta (cos delta, sin delta)`, `beta' = a`, `delta' = omega`.
    DifferentialDrive,
    /// A multirotor as a point mass in space: `p' = v`, `v' = u`, its thrust bounded
    /// ([`QuadrotorBounds`]).
    Quadrotor,
}
