//! A leader's trajectory tracking: leaders know their absolute position (GPS) and follow the
//! plan with a PD law plus the plan's acceleration, through their own dynamics. Started on
//! the plan, they follow it exactly.

use crate::config::{ControllerConfig, LeaderConfig};
use crate::input_map::{input_map, inverse_input_map};
use crate::Controller;
use swarm_types::config::DynamicsKind;
#[allow(unused_imports)]
use swarm_types::float::*;
use swarm_types::messages::{Command, Diagnostics, Measurement, Mode, MESSAGE_FORMAT_VERSION};
use swarm_types::Plan;
use swarm_types::{InputLimit, Vec2};

pub struct LeaderController {
    id: u32,
    dynamics: DynamicsKind,
    bounds: Option<InputLimit>,
    plan: Plan,
    config: LeaderConfig,
}

impl LeaderController {
    pub fn new(config: &ControllerConfig, leader: &LeaderConfig) -> Self {
        LeaderController {
            id: config.id,
            dynamics: config.dynamics,
            bounds: config.bounds,
            plan: config.plan,
            config: leader.clone(),
        }
    }
}

impl Controller for LeaderController {
    fn step(&mut self, m: &Measurement, out: &mut Command) {
        let plan = self.plan.sample(m.time);
        let v = Vec2::from(m.own_velocity);
        let mut diag = Diagnostics {
            mode: Mode::Leader,
            ..Diagnostics::default()
        };
        let tracking = self.config.tracking;
        let mut accel = plan.acceleration + (plan.velocity - v) * tracking.kv;
        if m.has_own_position != 0 {
            let error = self.config.desired + plan.offset - Vec2::from(m.own_position);
            accel += error * tracking.kp;
            diag.target = error.into();
        } else {
            diag.degenerate = 1; // no position fix: velocity tracking only
        }
        let h = input_map(
            self.dynamics,
            m.own_heading,
            m.own_speed,
            self.config.min_speed,
        );
        let nominal = inverse_input_map(&h) * accel;
        let input = self.bounds.map_or(nominal, |b| b.clamp(nominal));
        diag.nominal_input = nominal.into();
        diag.qp_active = u8::from(input != nominal);
        *out = Command {
            format_version: MESSAGE_FORMAT_VERSION,
            agent_id: self.id,
            tick: m.tick,
            input: input.into(),
            diagnostics: diag,
            ..Command::default()
        };
    }
}
