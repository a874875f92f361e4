//! One follower's controller (paper Theorem 3), in four named stages, each a method with its
//! own test:
//! 1. [`FollowerController::reference_views`]: each reference live from the measurement, or
//!    dead-reckoned from its last sighting while out of range;
//! 2. [`FollowerController::select_target`]: the switching rule (eq. 15-16, with hysteresis)
//!    and the bearing-guided or rigidity-critical target with its velocity;
//! 3. [`crate::nominal::backstepping_eq17`]: the nominal law;
//! 4. [`FollowerController::reach_cbf_qp`]: the reach-CBF constraint and the QP that corrects
//!    the nominal input.
//!
//! Everything comes from the agent's own measurement.

use crate::cbf::{CbfDemand, ReachCbf};
use crate::config::{ControllerConfig, FollowerConfig};
use crate::nominal::backstepping_eq17;
use crate::qp::safe::SafeQp;
use crate::qp::{best_in_bounds, is_feasible, solver_for, FollowerQp, QpProblem, QpSolver};
use crate::safety::SafetyFilter;
use crate::space::{Euclidean, Space};
use crate::{Controller, ControllerError};
use nalgebra::SMatrix;
use swarm_types::config::DynamicsKind;
#[allow(unused_imports)]
use swarm_types::float::*;
use swarm_types::geometry::{bearing, from_wire, resized, to_wire};
use swarm_types::messages::{
    Command, Diagnostics, Measurement, Mode, QpStatus, MESSAGE_FORMAT_VERSION,
};
use swarm_types::Plan;
use swarm_types::{InputLimit, Vector};

/// The last live measurement of a reference, for dead-reckoning it while out of range.
#[derive(Clone, Copy, Debug)]
struct Sighting<const D: usize> {
    relative: Vector<D>,
    /// The reference's own (absolute-frame) velocity.
    velocity: Vector<D>,
    time: f64,
    /// Own odometry at that time.
    odometry: Vector<D>,
}

/// A reference as the follower sees it this tick.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ReferenceView<const D: usize> {
    /// `p_j - p_i` (m).
    pub relative: Vector<D>,
    /// The reference's own velocity `v_j` (m/s).
    pub velocity: Vector<D>,
    /// Out of range: dead-reckoned from its last sighting.
    pub stale: bool,
}

/// The target chosen this tick (stage 2).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TargetChoice<const D: usize> {
    pub mode: Mode,
    /// `p_T` in the agent's frame (m).
    pub position: Vector<D>,
    /// `v_T` (m/s): the plan's velocity in b-mode, the farther reference's in r-mode.
    pub velocity: Vector<D>,
    /// The target geometry fell back from the paper's definition.
    pub fallback: bool,
}

/// What the reach-CBF and the QP made of the nominal input (stage 4).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Correction<const D: usize> {
    pub input: Vector<D>,
    pub demand: CbfDemand<D>,
    pub qp_status: QpStatus,
    pub qp_solved: bool,
    /// The bounds or the constraint moved the input away from the nominal one.
    pub active: bool,
    /// The constraint could not steer, or could not be met in the bounds or solved.
    pub degenerate: bool,
}

/// A follower's controller in the plane (`D = 2`) or in space (`D = 3`).
pub struct FollowerController<const D: usize>
where
    Euclidean: Space<D>,
{
    id: u32,
    dynamics: DynamicsKind,
    bounds: Option<InputLimit<D>>,
    plan: Plan,
    config: FollowerConfig,
    /// `g^d_ij1`, `g^d_ij2` in the controller's space.
    desired_bearings: [Vector<D>; 2],
    sin_nu_safe: f64,
    /// The side of the reference base the desired position is on.
    desired_side: <Euclidean as Space<D>>::Side,
    mode: Mode,
    started: bool,
    cbf: ReachCbf,
    solver: FollowerQp<D>,
    /// Own displacement integrated from own velocity (trapezoidal), for dead-reckoning.
    odometry: Vector<D>,
    last_time: f64,
    last_velocity: Vector<D>,
    sightings: [Option<Sighting<D>>; 2],
    /// Collision avoidance, when the scenario asks for it, and its QP's solver.
    safety: Option<(SafetyFilter, SafeQp<D>)>,
}

impl<const D: usize> FollowerController<D>
where
    Euclidean: Space<D>,
{
    pub fn new(config: &ControllerConfig, f: &FollowerConfig) -> Result<Self, ControllerError> {
        let shape = config.bounds.map(|b| b.kind());
        let solver = solver_for(f.controller.qp_solver, shape, config.id)?;
        let desired_bearings = f.desired_bearings.map(|g| resized(&g));
        Ok(FollowerController {
            id: config.id,
            dynamics: config.dynamics,
            bounds: config.bounds.map(|b| b.narrow::<D>()),
            plan: config.plan,
            config: f.clone(),
            desired_bearings,
            sin_nu_safe: f.sensing.nu_safe_deg.to_radians().sin(),
            desired_side: Euclidean::desired_side(&desired_bearings[0], &desired_bearings[1]),
            mode: Mode::Bearing,
            started: false,
            cbf: ReachCbf::new(
                f.reach_cbf.gamma_deg.to_radians(),
                f.reach_cbf.tau,
                f.controller.min_speed,
                f.controller.min_target_distance,
            ),
            solver,
            odometry: Vector::<D>::zeros(),
            last_time: 0.0,
            last_velocity: Vector::<D>::zeros(),
            sightings: [None; 2],
            safety: match config.safety {
                Some(spec) => Some((
                    SafetyFilter::new(spec, config.bounds.map(|b| b.narrow::<D>().largest_norm())),
                    SafeQp::new(
                        f.controller.qp_solver,
                        config.bounds.map(|b| b.narrow::<D>()),
                        config.id,
                    )?,
                )),
                None => None,
            },
        })
    }

    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// Own displacement since the start, from odometry alone (trapezoidal rule).
    fn integrate_odometry(&mut self, m: &Measurement, v: Vector<D>) {
        if self.started {
            self.odometry += (self.last_velocity + v) * (0.5 * (m.time - self.last_time));
        }
        self.last_time = m.time;
        self.last_velocity = v;
    }

    /// Stage 1: both references as seen this tick (`v` is own velocity). A reference in range
    /// is taken live and remembered; one out of range is dead-reckoned: last position plus last
    /// velocity times the time since, minus own displacement since. `None` for a reference never
    /// seen.
    pub fn reference_views(
        &mut self,
        m: &Measurement,
        v: Vector<D>,
    ) -> [Option<ReferenceView<D>>; 2] {
        [self.view(m, 0, v), self.view(m, 1, v)]
    }

    fn view(&mut self, m: &Measurement, k: usize, v: Vector<D>) -> Option<ReferenceView<D>> {
        if let Some(n) = m.neighbour(self.config.references[k]) {
            let relative = from_wire::<D>(&n.relative_position);
            let velocity = v + from_wire::<D>(&n.relative_velocity);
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

    /// The switching rule (eq. 15): r-mode when a reference is farther than `R_crit` or the
    /// references are nearly collinear (`sin nu < sin nu_safe`); r-mode is left only below
    /// `R_crit - hysteresis`.
    fn next_mode(&self, refs: &[ReferenceView<D>; 2]) -> Mode {
        if !self.config.controller.rigidity_maintenance {
            return Mode::Bearing;
        }
        let far = refs[0].relative.norm().max(refs[1].relative.norm());
        let sin_nu = match (bearing(&refs[0].relative), bearing(&refs[1].relative)) {
            (Some(g1), Some(g2)) => Euclidean::non_collinearity(&g1, &g2),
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

    /// Stage 2: the mode (eq. 15) and its target with the target velocity (eq. 16): the
    /// bearing-guided target moving with the plan, or the rigidity-critical apex moving with the
    /// farther reference.
    pub fn select_target(
        &self,
        refs: &[ReferenceView<D>; 2],
        plan_velocity: Vector<D>,
    ) -> TargetChoice<D> {
        let mode = self.next_mode(refs);
        let [r1, r2] = *refs;
        match mode {
            Mode::Rigidity => {
                let t = Euclidean::rigidity_critical(
                    r1.relative,
                    r2.relative,
                    self.config.sensing.eta,
                    self.desired_side,
                );
                let farther = if r1.relative.norm() >= r2.relative.norm() {
                    r1
                } else {
                    r2
                };
                TargetChoice {
                    mode,
                    position: t.position,
                    velocity: farther.velocity,
                    fallback: t.fallback,
                }
            }
            _ => {
                let [g1, g2] = self.desired_bearings;
                let t = Euclidean::bearing_guided(r1.relative, r2.relative, g1, g2);
                TargetChoice {
                    mode,
                    position: t.position,
                    velocity: plan_velocity,
                    fallback: t.fallback,
                }
            }
        }
    }

    /// Stage 4: the reach-CBF's constraint for this tick (eq. 13-14) and the QP (eq. 17) that
    /// moves `nominal` the least to meet it within the input bounds. Without a constraint the
    /// input is the clamped nominal one; when the bounds cannot meet it, the bound corner that
    /// does most for it.
    pub fn reach_cbf_qp(
        &mut self,
        v: Vector<D>,
        target: &TargetChoice<D>,
        h: &SMatrix<f64, D, D>,
        nominal: Vector<D>,
    ) -> Correction<D> {
        let demand = self.cbf.demand(v, target.position, target.velocity, h);
        self.papers_qp(demand, nominal)
    }

    /// The paper's QP (eq. 17) on this tick's reach-CBF demand.
    fn papers_qp(&mut self, demand: CbfDemand<D>, nominal: Vector<D>) -> Correction<D> {
        let clamp = |u: Vector<D>| self.bounds.map_or(u, |b| b.clamp(u));
        let mut out = Correction {
            input: clamp(nominal),
            demand,
            qp_status: QpStatus::NotRun,
            qp_solved: false,
            active: false,
            degenerate: demand.degenerate,
        };
        out.active = out.input != nominal;
        let Some(constraint) = demand.constraint else {
            return out;
        };
        if is_feasible(&constraint, self.bounds.as_ref()) {
            let solution = self.solver.solve(&QpProblem {
                nominal,
                constraint,
                bounds: self.bounds,
            });
            out.qp_solved = true;
            out.active |= constraint.normal.dot(&nominal) < constraint.offset;
            out.qp_status = solution.status;
            if solution.converged() && solution.input.iter().all(|x| x.is_finite()) {
                out.input = clamp(solution.input);
            } else {
                out.degenerate = true;
                if solution.converged() {
                    out.qp_status = QpStatus::NotConverged;
                }
            }
            return out;
        }
        out.degenerate = true;
        match self.bounds {
            // The bounds cannot meet the constraint: do the most they allow for it.
            Some(b) => {
                out.input = best_in_bounds(&constraint, &b, nominal);
                out.active = true;
                out.qp_status = QpStatus::InfeasibleInBounds;
            }
            // Without bounds only non-finite data makes a half-space infeasible.
            None => out.qp_status = QpStatus::DataRejected,
        }
        out
    }
}

impl<const D: usize> FollowerController<D>
where
    Euclidean: Space<D>,
{
    /// Stage 4 with collision avoidance: the reach-CBF half-space softened, every sensed
    /// barrier half-space that can bind hard, in one QP ([`crate::qp::safe`]); the input that
    /// falls least short of the barriers when the limit cannot meet them; the paper's QP when
    /// none binds. The reach half-space counts as relaxed for safety when the limit alone would
    /// have met it.
    pub fn safe_reach_cbf_qp(
        &mut self,
        m: &Measurement,
        target: &TargetChoice<D>,
        h: &SMatrix<f64, D, D>,
        nominal: Vector<D>,
        diag: &mut Diagnostics,
    ) -> Correction<D> {
        let v = from_wire::<D>(&m.own_velocity);
        let demand = self.cbf.demand(v, target.position, target.velocity, h);
        let reach = demand.constraint;
        let Some((filter, solver)) = &mut self.safety else {
            return self.papers_qp(demand, nominal);
        };
        let inverse = Euclidean::inverse_input_map(h);
        let f = filter.filter(solver, m, (h, &inverse), nominal, reach, self.bounds);
        if f.unconstrained {
            // No barrier binds: the paper's QP, as without [safety].
            return self.papers_qp(demand, nominal);
        }
        let limit_allows = reach.is_some_and(|c| is_feasible(&c, self.bounds.as_ref()));
        diag.safety_constraints = f.constraints.min(u8::MAX as usize) as u8;
        diag.safety_braked = u8::from(f.braked);
        diag.reach_relaxed = u8::from(f.relaxation > 0.0 && limit_allows);
        let solved = reach.is_some() || f.constraints > 0;
        Correction {
            input: f.input,
            demand,
            qp_status: if solved { f.status } else { QpStatus::NotRun },
            qp_solved: solved,
            active: f.input != nominal,
            degenerate: demand.degenerate || (reach.is_some() && !limit_allows) || f.braked,
        }
    }
}

impl<const D: usize> Controller for FollowerController<D>
where
    Euclidean: Space<D>,
{
    fn step(&mut self, m: &Measurement, out: &mut Command) {
        let v = from_wire::<D>(&m.own_velocity);
        self.integrate_odometry(m, v);
        let mut diag = Diagnostics::default();
        let plan_velocity = resized(&self.plan.velocity(m.time));

        let target = match self.reference_views(m, v) {
            [Some(r1), Some(r2)] => {
                diag.stale_references = u8::from(r1.stale) | (u8::from(r2.stale) << 1);
                let choice = self.select_target(&[r1, r2], plan_velocity);
                if choice.mode != self.mode || !self.started {
                    self.cbf.restart();
                }
                self.mode = choice.mode;
                choice
            }
            // A reference never seen (impossible after validation): match the plan's velocity.
            _ => {
                diag.stale_references = 0b11;
                TargetChoice {
                    mode: self.mode,
                    position: Vector::<D>::zeros(),
                    velocity: plan_velocity,
                    fallback: true,
                }
            }
        };
        diag.target_fallback = u8::from(target.fallback);
        self.started = true;

        let h = Euclidean::input_map(
            self.dynamics,
            m.own_heading,
            m.own_speed,
            self.config.controller.min_speed,
        );
        let nominal =
            backstepping_eq17(target.position, target.velocity, v, &self.config.gains, &h);
        let c = match self.safety {
            None => self.reach_cbf_qp(v, &target, &h, nominal),
            Some(_) => self.safe_reach_cbf_qp(m, &target, &h, nominal, &mut diag),
        };

        diag.qp_solved = u8::from(c.qp_solved);
        diag.qp_active = u8::from(c.active);
        diag.degenerate = u8::from(c.degenerate);
        diag.qp_status = c.qp_status;
        diag.mode = self.mode;
        diag.cbf_phase = c.demand.phase;
        diag.barrier = c.demand.barrier;
        diag.target = to_wire(&target.position);
        diag.nominal_input = to_wire(&nominal);
        *out = Command {
            format_version: MESSAGE_FORMAT_VERSION,
            agent_id: self.id,
            tick: m.tick,
            input: to_wire(&c.input),
            diagnostics: diag,
            ..Command::default()
        };
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use swarm_model::Scenario;
    use swarm_types::geometry::{Vec2, Vec3};

    /// A planar point of a scenario (z = 0) as the planar controller sees it.
    fn flat(p: Vec3) -> Vec2 {
        resized(&p)
    }
    use swarm_types::messages::{CbfPhase, NeighbourMeasurement};

    const CASE_II: &str = include_str!("../../../scenarios/paper-case-ii.toml");

    /// Agent 7 (at `p7`) measuring references 3 and 4 at the given positions, all moving at `v`.
    fn measurement(t: f64, p7: Vec2, refs: &[(u32, Vec2)], v: Vec2) -> Measurement {
        let mut m = Measurement {
            time: t,
            agent_id: 7,
            own_velocity: to_wire(&v),
            own_speed: v.norm(),
            ..Measurement::default()
        };
        for (k, &(id, p)) in refs.iter().enumerate() {
            m.neighbours[k] = NeighbourMeasurement {
                id,
                relative_position: to_wire(&(p - p7)),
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
        let config = scenario.controller_config(seven).unwrap();
        let crate::config::RoleConfig::Follower(f) = &config.role else {
            panic!("7 follows")
        };
        let mut c = FollowerController::<2>::new(&config, f).unwrap();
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
            let mut fresh = FollowerController::<2>::new(&config, f).unwrap();
            fresh.step(
                &measurement(t, p7 + shift, &[(3, p3 + shift), (4, p4 + shift)], v),
                &mut truth,
            );
        }
        assert_eq!(out.diagnostics.stale_references, 0b10);
        let (a, b) = (
            from_wire::<2>(&out.diagnostics.target),
            from_wire::<2>(&truth.diagnostics.target),
        );
        assert!(
            (a - b).norm() < 1e-12,
            "dead-reckoned target {a} vs live {b}"
        );
    }

    /// Agent 7 of case (iii) (rigidity maintenance on), fresh.
    fn case_iii_seven() -> (Scenario, FollowerController<2>) {
        let scenario = Scenario::from_toml(swarm_model::DEFAULT_SCENARIO, "t").unwrap();
        let seven = scenario.index_of(7).unwrap();
        let config = scenario.controller_config(seven).unwrap();
        let crate::config::RoleConfig::Follower(f) = &config.role else {
            panic!("7 follows")
        };
        let c = FollowerController::new(&config, f).unwrap();
        (scenario, c)
    }

    fn view(relative: Vec2) -> ReferenceView<2> {
        ReferenceView {
            relative,
            velocity: Vec2::new(0.25, 0.0),
            stale: false,
        }
    }

    #[test]
    fn reference_views_are_live_when_sensed_and_none_before_the_first_sighting() {
        let (_, mut c) = case_iii_seven();
        let v = Vec2::new(0.25, 0.0);
        let p7 = Vec2::new(0.0, 2.0);
        let m = measurement(0.0, p7, &[(3, Vec2::new(-0.5, 1.0))], v);
        let [r3, r4] = c.reference_views(&m, v);
        let r3 = r3.expect("reference 3 is sensed");
        assert_eq!(r3.relative, Vec2::new(-0.5, -1.0));
        assert_eq!(
            r3.velocity, v,
            "relative velocity 0: the reference moves as the agent"
        );
        assert!(!r3.stale);
        assert!(r4.is_none(), "reference 4 was never seen");
    }

    #[test]
    fn target_selection_tracks_the_desired_position_until_a_reference_is_critical() {
        let (scenario, c) = case_iii_seven();
        let a = |id: u32| flat(scenario.agents[scenario.index_of(id).unwrap()].desired);
        let plan_v = Vec2::new(0.25, 0.0);
        // References in place, the agent 0.1 m right of its desired position.
        let p7 = a(7) + Vec2::new(0.1, 0.0);
        let refs = [view(a(3) - p7), view(a(4) - p7)];
        let b = c.select_target(&refs, plan_v);
        assert_eq!(b.mode, Mode::Bearing);
        assert!(
            (b.position - Vec2::new(-0.1, 0.0)).norm() < 1e-12,
            "p_T^b = p^d - p"
        );
        assert_eq!(b.velocity, plan_v);
        // Reference 4 beyond R_crit: the rigidity-critical apex, at eta from both, moving with 4.
        let r_crit = scenario.sensing.r_crit();
        let far = Vec2::new(r_crit + 0.01, 0.0);
        let mut r4 = view(far);
        r4.velocity = Vec2::new(0.3, 0.1);
        let r = c.select_target(&[view(Vec2::new(0.5, -1.0)), r4], plan_v);
        assert_eq!(r.mode, Mode::Rigidity);
        let eta = scenario.sensing.eta;
        assert!(((r.position - Vec2::new(0.5, -1.0)).norm() - eta).abs() < 1e-9);
        assert!(((r.position - far).norm() - eta).abs() < 1e-9);
        assert_eq!(r.velocity, r4.velocity, "v_T = v_j_crit");
    }

    #[test]
    fn r_mode_is_left_only_below_r_crit_minus_the_hysteresis() {
        let (scenario, mut c) = case_iii_seven();
        let s = scenario.sensing;
        let near = view(Vec2::new(0.0, -1.0));
        let at = |d: f64| [near, view(Vec2::new(d, -0.2).normalize() * d)];
        c.mode = Mode::Rigidity;
        let between = s.r_crit() - 0.5 * s.hysteresis;
        assert_eq!(
            c.select_target(&at(between), Vec2::zeros()).mode,
            Mode::Rigidity
        );
        c.mode = Mode::Bearing;
        assert_eq!(
            c.select_target(&at(between), Vec2::zeros()).mode,
            Mode::Bearing
        );
        c.mode = Mode::Rigidity;
        let below = s.r_crit() - 1.5 * s.hysteresis;
        assert_eq!(
            c.select_target(&at(below), Vec2::zeros()).mode,
            Mode::Bearing
        );
    }

    #[test]
    fn the_qp_stage_meets_the_reach_constraint_and_passes_the_nominal_input_otherwise() {
        let (_, mut c) = case_iii_seven();
        let h = nalgebra::Matrix2::identity();
        // Moving along +y with the target along +x: misaligned, the constraint is due.
        let v = Vec2::new(0.0, 0.3);
        let target = TargetChoice {
            mode: Mode::Bearing,
            position: Vec2::new(1.0, 0.0),
            velocity: Vec2::zeros(),
            fallback: false,
        };
        let nominal = Vec2::new(0.0, 0.5);
        let out = c.reach_cbf_qp(v, &target, &h, nominal);
        assert_eq!(out.demand.phase, CbfPhase::Active);
        let hs = out.demand.constraint.expect("a constraint is due");
        assert!(out.qp_solved && out.active && !out.degenerate);
        assert_eq!(out.qp_status, QpStatus::Optimal);
        assert!(
            hs.normal.dot(&out.input) >= hs.offset - 1e-6,
            "the constraint holds"
        );
        assert!(
            hs.normal.dot(&nominal) < hs.offset,
            "the nominal input broke it"
        );
        // Aligned at the start of a new interval: nothing to reach, the nominal input passes.
        c.cbf.restart();
        let aligned = Vec2::new(0.3, 0.0);
        let out = c.reach_cbf_qp(aligned, &target, &h, nominal);
        assert_eq!(out.demand.phase, CbfPhase::Reached);
        assert_eq!(
            (out.input, out.qp_status, out.qp_solved),
            (nominal, QpStatus::NotRun, false)
        );
    }
}
