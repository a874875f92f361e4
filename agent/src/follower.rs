//! One follower's controller (paper Theorem 3): pick the target (bearing-guided or
//! rigidity-critical, with hysteresis), compute the nominal input, and correct it with the
//! reach-CBF QP. Everything comes from the agent's own measurement.

use crate::cbf::ReachCbf;
use crate::config::{ControllerConfig, FollowerConfig, InputBox};
use crate::input_map::{input_map, inverse_input_map};
use crate::qp::{best_in_box, is_feasible, AnySolver, QpProblem, QpSolver};
use crate::targets::{bearing_guided, rigidity_critical};
use crate::ControllerError;
use swarm_model::geometry::{bearing, cross};
use swarm_model::messages::{Command, Diagnostics, Measurement, Mode, MESSAGE_FORMAT_VERSION};
use swarm_model::plan::Plan;
use swarm_model::scenario::DynamicsKind;
use swarm_model::Vec2;

/// The last live measurement of a reference, for dead-reckoning it while out of range.
#[derive(Clone, Copy, Debug)]
struct Sighting {
    relative: Vec2,
    /// The reference's own (absolute-frame) velocity.
    velocity: Vec2,
    time: f64,
    /// Own odometry at that time.
    odometry: Vec2,
}

/// A reference as the follower sees it this tick.
#[derive(Clone, Copy, Debug)]
struct ReferenceView {
    relative: Vec2,
    velocity: Vec2,
    stale: bool,
}

pub struct FollowerController {
    id: u32,
    dynamics: DynamicsKind,
    bounds: Option<InputBox>,
    plan: Plan,
    config: FollowerConfig,
    sin_nu_safe: f64,
    /// Sign of `g^d_ij1 x g^d_ij2`: the side of the reference base the desired position is on.
    desired_side: f64,
    mode: Mode,
    started: bool,
    cbf: ReachCbf,
    solver: AnySolver,
    /// Own displacement integrated from own velocity (trapezoidal), for dead-reckoning.
    odometry: Vec2,
    last_time: f64,
    last_velocity: Vec2,
    sightings: [Option<Sighting>; 2],
}

impl FollowerController {
    pub fn new(config: &ControllerConfig, f: &FollowerConfig) -> Result<Self, ControllerError> {
        let solver =
            AnySolver::new(f.controller.qp_solver, config.bounds.is_some()).map_err(|e| {
                ControllerError::Solver {
                    id: config.id,
                    message: e.to_string(),
                }
            })?;
        Ok(FollowerController {
            id: config.id,
            dynamics: config.dynamics,
            bounds: config.bounds,
            plan: config.plan.clone(),
            config: f.clone(),
            sin_nu_safe: f.sensing.nu_safe_deg.to_radians().sin(),
            desired_side: cross(&f.desired_bearings[0], &f.desired_bearings[1]).signum(),
            mode: Mode::Bearing,
            started: false,
            cbf: ReachCbf::new(
                f.reach_cbf.gamma_deg.to_radians(),
                f.reach_cbf.tau,
                f.controller.min_speed,
                f.controller.min_target_distance,
            ),
            solver,
            odometry: Vec2::zeros(),
            last_time: 0.0,
            last_velocity: Vec2::zeros(),
            sightings: [None; 2],
        })
    }

    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// Live measurement of reference `k`, or its dead-reckoned estimate: last position plus
    /// last velocity times the time since, minus own displacement since.
    fn view(&mut self, m: &Measurement, k: usize, v: Vec2) -> Option<ReferenceView> {
        if let Some(n) = m.neighbour(self.config.references[k]) {
            let relative = Vec2::from(n.relative_position);
            let velocity = v + Vec2::from(n.relative_velocity);
            self.sightings[k] = Some(Sighting {
                relative,
                velocity,
                time: m.time,
                odometry: self.odometry,
            });
            return Some(ReferenceView {
                relative,
                velocity,
                stale: false,
            });
        }
        self.sightings[k].map(|s| ReferenceView {
            relative: s.relative + s.velocity * (m.time - s.time) - (self.odometry - s.odometry),
            velocity: s.velocity,
            stale: true,
        })
    }

    fn next_mode(&self, refs: &[ReferenceView; 2]) -> Mode {
        if !self.config.controller.rigidity_maintenance {
            return Mode::Bearing;
        }
        let far = refs[0].relative.norm().max(refs[1].relative.norm());
        let sin_nu = match (bearing(&refs[0].relative), bearing(&refs[1].relative)) {
            (Some(g1), Some(g2)) => cross(&g1, &g2).abs(),
            _ => 0.0,
        };
        let r_crit = self.config.sensing.r_crit();
        let limit = match self.mode {
            Mode::Rigidity => r_crit - self.config.sensing.hysteresis,
            _ => r_crit,
        };
        if far > limit || sin_nu < self.sin_nu_safe {
            Mode::Rigidity
        } else {
            Mode::Bearing
        }
    }

    pub fn step(&mut self, m: &Measurement, out: &mut Command) {
        let v = Vec2::from(m.own_velocity);
        if self.started {
            self.odometry += (self.last_velocity + v) * (0.5 * (m.time - self.last_time));
        }
        self.last_time = m.time;
        self.last_velocity = v;
        let mut diag = Diagnostics::default();
        let views = [self.view(m, 0, v), self.view(m, 1, v)];
        let plan_velocity = self.plan.sample(m.time).velocity;

        let (target, target_velocity) = match views {
            [Some(r1), Some(r2)] => {
                let refs = [r1, r2];
                diag.stale_references = u8::from(r1.stale) | (u8::from(r2.stale) << 1);
                let mode = self.next_mode(&refs);
                if mode != self.mode || !self.started {
                    self.cbf.restart();
                }
                self.mode = mode;
                match mode {
                    Mode::Rigidity => {
                        let t = rigidity_critical(
                            r1.relative,
                            r2.relative,
                            self.config.sensing.eta,
                            self.desired_side,
                        );
                        diag.target_fallback = u8::from(t.fallback);
                        let farther = if r1.relative.norm() >= r2.relative.norm() {
                            r1
                        } else {
                            r2
                        };
                        (t.position, farther.velocity)
                    }
                    _ => {
                        let [g1, g2] = self.config.desired_bearings;
                        let t = bearing_guided(r1.relative, r2.relative, g1, g2);
                        diag.target_fallback = u8::from(t.fallback);
                        (t.position, plan_velocity)
                    }
                }
            }
            // A reference never seen (impossible after validation): match the plan's velocity.
            _ => {
                diag.stale_references = 0b11;
                diag.target_fallback = 1;
                (Vec2::zeros(), plan_velocity)
            }
        };
        self.started = true;

        let k1 = self.config.gains.kappa1;
        let k2 = self.config.gains.kappa2;
        let h = input_map(
            self.dynamics,
            m.own_heading,
            m.own_speed,
            self.config.controller.min_speed,
        );
        let xi_v = target_velocity - v + target * k1;
        let accel = -target * k1 + (target_velocity - v) * k1 + xi_v * k2;
        let nominal = inverse_input_map(&h) * accel;

        let demand = self.cbf.demand(v, target, target_velocity, &h);
        let clamp = |u: Vec2| self.bounds.map_or(u, |b| b.clamp(u));
        let mut input = clamp(nominal);
        diag.qp_active = u8::from(input != nominal);
        diag.degenerate = u8::from(demand.degenerate);
        if let Some(constraint) = demand.constraint {
            if is_feasible(&constraint, self.bounds.as_ref()) {
                let solution = self.solver.solve(&QpProblem {
                    nominal,
                    constraint,
                    bounds: self.bounds,
                });
                diag.qp_solved = 1;
                diag.qp_active |= u8::from(constraint.normal.dot(&nominal) < constraint.offset);
                if solution.converged && solution.input.iter().all(|x| x.is_finite()) {
                    input = clamp(solution.input);
                } else {
                    diag.degenerate = 1;
                }
            } else {
                // The bounds cannot meet the constraint: do the most they allow for it.
                let b = self
                    .bounds
                    .as_ref()
                    .expect("always feasible without bounds");
                input = best_in_box(&constraint, b);
                diag.qp_active = 1;
                diag.degenerate = 1;
            }
        }

        diag.mode = self.mode;
        diag.cbf_phase = demand.phase;
        diag.barrier = demand.barrier;
        diag.target = target.into();
        diag.nominal_input = nominal.into();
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

#[cfg(test)]
mod tests {
    use super::*;
    use swarm_model::messages::NeighbourMeasurement;
    use swarm_model::Scenario;

    const CASE_II: &str = include_str!("../../scenarios/paper-case-ii.toml");

    /// Agent 7 (at `p7`) measuring references 3 and 4 at the given positions, all moving at `v`.
    fn measurement(t: f64, p7: Vec2, refs: &[(u32, Vec2)], v: Vec2) -> Measurement {
        let mut m = Measurement {
            time: t,
            agent_id: 7,
            own_velocity: v.into(),
            own_speed: v.norm(),
            ..Measurement::default()
        };
        for (k, &(id, p)) in refs.iter().enumerate() {
            m.neighbours[k] = NeighbourMeasurement {
                id,
                relative_position: (p - p7).into(),
                ..Default::default()
            };
        }
        m.neighbour_count = refs.len() as u32;
        m
    }

    #[test]
    fn a_lost_reference_is_dead_reckoned_from_its_last_sighting() {
        let scenario = Scenario::from_toml(CASE_II, "t").unwrap();
        let seven = scenario.index_of(7).unwrap();
        let config = ControllerConfig::from_scenario(&scenario, seven);
        let crate::config::RoleConfig::Follower(f) = &config.role else {
            panic!("7 follows")
        };
        let mut c = FollowerController::new(&config, f).unwrap();
        let v = Vec2::new(0.2, 0.05);
        let (p3, p4, p7) = (
            Vec2::new(-0.5, 0.8),
            Vec2::new(0.6, 0.75),
            Vec2::new(0.1, 2.2),
        );
        let mut out = Command::default();
        let mut truth = Command::default();
        // Everyone moves at v; reference 4 goes out of sight after the first tick.
        c.step(&measurement(0.0, p7, &[(3, p3), (4, p4)], v), &mut out);
        for k in 1..=500 {
            let t = k as f64 * 1e-3;
            let shift = v * t;
            c.step(&measurement(t, p7 + shift, &[(3, p3 + shift)], v), &mut out);
            let mut fresh = FollowerController::new(&config, f).unwrap();
            fresh.step(
                &measurement(t, p7 + shift, &[(3, p3 + shift), (4, p4 + shift)], v),
                &mut truth,
            );
        }
        assert_eq!(out.diagnostics.stale_references, 0b10);
        let (a, b) = (
            Vec2::from(out.diagnostics.target),
            Vec2::from(truth.diagnostics.target),
        );
        assert!(
            (a - b).norm() < 1e-12,
            "dead-reckoned target {a} vs live {b}"
        );
    }
}
