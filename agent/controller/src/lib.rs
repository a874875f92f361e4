//! The formation controller of the paper, as a pure library: a [`Controller`] takes what an
//! agent receives (a [`Measurement`]) and writes its [`Command`], with no clock, I/O or IPC
//! inside. One implementation for the plane and for space: the controllers are generic over
//! their dimension `D`, and [`space::Space`] holds the few rules whose formulas depend on it.
//! The agent process, the in-process simulator, replay and the tests all call this code.
//!
//! Without its default `clarabel` feature the crate is `#![no_std]` and never allocates: a
//! follower solves its QP with the exact projection, and [`FormationController`] holds either
//! role by value. That build is what an onboard computer embeds.

#![cfg_attr(not(feature = "std"), no_std)]

#[cfg(feature = "clarabel")]
extern crate alloc;

pub mod cbf;
pub mod follower;
pub mod input_map;
pub mod leader;
pub mod nominal;
pub mod null;
pub mod qp;
pub mod safety;
pub mod space;
pub mod targets;

pub use follower::FollowerController;
pub use leader::LeaderController;
pub use null::NullController;
pub use swarm_types::config::{self, ControllerConfig};
use swarm_types::messages::{Command, Measurement};

/// One agent's controller. Leaders track the plan, followers run the reach-CBF QP, the null
/// controller answers with zero inputs (the runtime's own cost in benchmarks).
pub trait Controller {
    /// Computes the command answering `measurement` into `command`. Allocation-free, and it
    /// never panics: a step that cannot be computed as the paper says is reported in the
    /// command's diagnostics.
    fn step(&mut self, measurement: &Measurement, command: &mut Command);
}

/// Why a controller could not be built.
#[derive(Debug)]
pub enum ControllerError {
    /// Clarabel refused the QP's fixed structure.
    #[cfg(feature = "clarabel")]
    Solver {
        id: u32,
        source: clarabel::solver::SolverError,
    },
    /// The configuration asks for Clarabel, which this build leaves out (no `clarabel`
    /// feature): only the exact projection is available.
    SolverNotBuilt { id: u32 },
    /// The dynamics cannot work in the configuration's dimension: a differential drive drives
    /// in the plane, a quadrotor flies in space.
    Dimension { id: u32, rule: &'static str },
}

impl core::fmt::Display for ControllerError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            #[cfg(feature = "clarabel")]
            ControllerError::Solver { id, .. } => {
                write!(f, "agent {id}: cannot set up the Clarabel QP solver")
            }
            ControllerError::Dimension { id, rule } => write!(f, "agent {id}: {rule}"),
            ControllerError::SolverNotBuilt { id } => write!(
                f,
                "agent {id}: controller.qp_solver = \"clarabel\", but this build has no Clarabel \
                 (feature `clarabel`): use \"projection\""
            ),
        }
    }
}

impl core::error::Error for ControllerError {
    fn source(&self) -> Option<&(dyn core::error::Error + 'static)> {
        match self {
            #[cfg(feature = "clarabel")]
            ControllerError::Solver { source, .. } => Some(source),
            ControllerError::SolverNotBuilt { .. } | ControllerError::Dimension { .. } => None,
        }
    }
}

/// One role's controller in the plane (`D = 2`) or in space (`D = 3`).
#[allow(clippy::large_enum_variant)] // by value on purpose: an onboard build has no heap
pub enum RoleController<const D: usize>
where
    space::Euclidean: space::Space<D>,
{
    Leader(LeaderController<D>),
    Follower(FollowerController<D>),
}

impl<const D: usize> RoleController<D>
where
    space::Euclidean: space::Space<D>,
{
    fn new(config: &ControllerConfig) -> Result<Self, ControllerError> {
        Ok(match &config.role {
            config::RoleConfig::Leader(l) => {
                RoleController::Leader(LeaderController::new(config, l)?)
            }
            config::RoleConfig::Follower(f) => {
                RoleController::Follower(FollowerController::new(config, f)?)
            }
        })
    }
}

impl<const D: usize> Controller for RoleController<D>
where
    space::Euclidean: space::Space<D>,
{
    fn step(&mut self, measurement: &Measurement, command: &mut Command) {
        match self {
            RoleController::Leader(c) => c.step(measurement, command),
            RoleController::Follower(c) => c.step(measurement, command),
        }
    }
}

/// The paper's controller for one agent, either role, in the space of its configuration,
/// held by value (no heap).
#[allow(clippy::large_enum_variant)] // by value on purpose: an onboard build has no heap
pub enum FormationController {
    Plane(RoleController<2>),
    Space(RoleController<3>),
}

impl FormationController {
    /// The controller for the agent `config` describes: a leader's tracking or a follower's
    /// reach-CBF QP, in the plane or in space.
    pub fn new(config: &ControllerConfig) -> Result<Self, ControllerError> {
        use config::{Dimension, DynamicsKind};
        let id = config.id;
        Ok(match (config.dimension, config.dynamics) {
            (Dimension::Plane, DynamicsKind::Quadrotor) => {
                let rule = "a quadrotor's controller works in space (dimension 3)";
                return Err(ControllerError::Dimension { id, rule });
            }
            (Dimension::Space, DynamicsKind::DifferentialDrive) => {
                let rule = "a differential drive's controller works in the plane (dimension 2)";
                return Err(ControllerError::Dimension { id, rule });
            }
            (Dimension::Plane, _) => FormationController::Plane(RoleController::new(config)?),
            (Dimension::Space, _) => FormationController::Space(RoleController::new(config)?),
        })
    }
}

impl Controller for FormationController {
    fn step(&mut self, measurement: &Measurement, command: &mut Command) {
        match self {
            FormationController::Plane(c) => c.step(measurement, command),
            FormationController::Space(c) => c.step(measurement, command),
        }
    }
}

/// The paper's controller for the agent `config` describes, boxed for runtimes that mix it
/// with other [`Controller`]s.
#[cfg(feature = "std")]
pub fn formation_controller(
    config: &ControllerConfig,
) -> Result<Box<dyn Controller>, ControllerError> {
    Ok(Box::new(FormationController::new(config)?))
}
