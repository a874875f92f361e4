//! A leader's trajectory tracking: leaders know their absolute position (GPS) and follow the
//! plan with a PD law plus the plan's acceleration, through their own dynamics. Started on
//! the plan, they follow it exactly.

use crate::config::{ControllerConfig, LeaderConfig};
use crate::qp::safe::SafeQp;
use crate::safety::SafetyFilter;
use crate::space::{Euclidean, Space};
use crate::Controller;
use crate::ControllerError;
use swarm_types::config::DynamicsKind;
use swarm_types::config::QpSolverKind;
#[allow(unused_imports)]
use swarm_types::float::*;
use swarm_types::geometry::{from_wire, resized, to_wire};
use swarm_types::messages::{Command, Diagnostics, Measurement, Mode, MESSAGE_FORMAT_VERSION};
use swarm_types::Plan;
use swarm_types::{InputLimit, Vector};

/// A leader's controller in the plane (`D = 2`) or in space (`D = 3`).
pub struct LeaderController<const D: usize> {
    id: u32,
    dynamics: DynamicsKind,
    bounds: Option<InputLimit<D>>,
    plan: Plan,
    config: LeaderConfig,
    /// Collision avoidance, when the scenario asks for it, and its QP's solver.
    safety: Option<(SafetyFilter, SafeQp<D>)>,
}

impl<const D: usize> LeaderController<D> {
    /// A leader solves its safety QP exactly (Clarabel only for a quadrotor's thrust set).
    pub fn new(config: &ControllerConfig, leader: &LeaderConfig) -> Result<Self, ControllerError> {
        let bounds = config.bounds.map(|b| b.narrow::<D>());
        Ok(LeaderController {
            id: config.id,
            dynamics: config.dynamics,
            bounds,
            plan: config.plan,
            config: leader.clone(),
            safety: match config.safety {
                Some(spec) => Some((
                    SafetyFilter::new(spec, bounds.map(|b| b.largest_norm())),
                    SafeQp::new(QpSolverKind::Projection, bounds, config.id)?,
                )),
                None => None,
            },
        })
    }
}

impl<const D: usize> Controller for LeaderController<D>
where
    Euclidean: Space<D>,
{
    fn step(&mut self, m: &Measurement, out: &mut Command) {
        let sample = self.plan.sample(m.time);
        let (offset, velocity, acceleration): (Vector<D>, Vector<D>, Vector<D>) = (
            resized(&sample.offset),
            resized(&sample.velocity),
            resized(&sample.acceleration),
        );
        let v = from_wire::<D>(&m.own_velocity);
        let mut diag = Diagnostics {
            mode: Mode::Leader,
            ..Diagnostics::default()
        };
        let tracking = self.config.tracking;
        let mut accel = acceleration + (velocity - v) * tracking.kv;
        if m.has_own_position != 0 {
            let error = resized(&self.config.desired) + offset - from_wire::<D>(&m.own_position);
            accel += error * tracking.kp;
            diag.target = to_wire(&error);
        } else {
            diag.degenerate = 1; // no position fix: velocity tracking only
        }
        let h = Euclidean::input_map(
            self.dynamics,
            m.own_heading,
            m.own_speed,
            self.config.min_speed,
        );
        let nominal = Euclidean::inverse_input_map(&h) * accel;
        let input = match &mut self.safety {
            None => self.bounds.map_or(nominal, |b| b.clamp(nominal)),
            // A leader keeps its share of every pair's barrier too, tracking the plan otherwise.
            Some((filter, solver)) => {
                let inverse = Euclidean::inverse_input_map(&h);
                let f = filter.filter(solver, m, (&h, &inverse), nominal, None, self.bounds);
                diag.safety_constraints = f.constraints.min(u8::MAX as usize) as u8;
                diag.safety_braked = u8::from(f.braked);
                diag.qp_solved = u8::from(f.constraints > 0);
                diag.qp_status = f.status;
                f.input
            }
        };
        diag.nominal_input = to_wire(&nominal);
        diag.qp_active = u8::from(input != nominal);
        *out = Command {
            format_version: MESSAGE_FORMAT_VERSION,
            agent_id: self.id,
            tick: m.tick,
            input: to_wire(&input),
            diagnostics: diag,
            ..Command::default()
        };
    }
}
