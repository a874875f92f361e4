//! Every rule a scenario must satisfy before it can run: the paper's assumptions (two
//! leaders, rigid leader subgraph, `det B_ff(0) != 0`, gain conditions, the `eta` range) and
//! the runtime's own limits. All violations are collected, not just the first.

use super::*;
use crate::geometry::{bearing, from_components, horizontal, is_bearing_rigid};
use crate::messages::MAX_NEIGHBOURS;
use crate::references::{assign, AssignmentError, AssignmentInput};
use crate::rigidity::RigidityMonitor;
use crate::sensing::{SensingGrid, SensingRange};
use std::collections::{HashMap, HashSet};

mod obstacles;
mod safety;

struct Rules {
    violations: Vec<Violation>,
    checks: Checks,
}

/// Which rules a scenario is held to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Checks {
    /// Every rule.
    All,
    /// Every rule but the numerical rigidity of the desired formation and of its reference
    /// pairs: a sparse factorization each (seconds at 10 000 agents), which accept or refuse
    /// and build nothing. For a file validated in full by whoever handed it over.
    AllButRigidity,
}

impl Rules {
    fn fail(&mut self, field: impl Into<String>, value: impl fmt::Debug, rule: impl Into<String>) {
        self.violations.push(Violation {
            field: field.into(),
            value: format!("{value:?}"),
            rule: rule.into(),
        });
    }

    fn check(&mut self, ok: bool, field: &str, value: impl fmt::Debug, rule: &str) {
        if !ok {
            self.fail(field, value, rule);
        }
    }

    fn positive(&mut self, field: &str, value: f64) {
        self.check(
            value.is_finite() && value > 0.0,
            field,
            value,
            "must be a finite number > 0",
        );
    }

    fn finite(&mut self, field: &str, value: &[f64]) {
        self.check(
            value.iter().all(|v| v.is_finite()),
            field,
            value,
            "must be finite",
        );
    }

    /// A vector of the scenario's `dimension`: that many components, all finite.
    fn vector(&mut self, field: &str, value: &[f64], dimension: Dimension) {
        let d = dimension.components();
        if value.len() == d {
            self.finite(field, value);
        } else {
            self.fail(
                field,
                value,
                format!("must have {d} components (dimension = {d})"),
            );
        }
    }
}

/// Whether an agent of this dynamics runs the planar controller in a scenario of `dimension`:
/// every agent of a planar scenario, and the ground robots (differential drives) of one in
/// space, which drive in the horizontal plane.
pub(crate) fn is_planar(dynamics: DynamicsKind, dimension: Dimension) -> bool {
    dimension == Dimension::Plane || dynamics == DynamicsKind::DifferentialDrive
}

pub(super) fn resolve(file: ScenarioFile, checks: Checks) -> Result<Scenario, Vec<Violation>> {
    let mut r = Rules {
        violations: Vec::new(),
        checks,
    };
    check_parameters(&mut r, &file);
    check_agents(&mut r, &file);
    if !r.violations.is_empty() {
        return Err(r.violations);
    }
    // Numbers and ids are sound: the geometric assumptions can be checked.
    let plan = file.plan.plan().map_err(|e| {
        vec![Violation {
            field: "plan.points".into(),
            value: format!("{} vertices", e.vertices),
            rule: e.to_string(),
        }]
    })?;
    let scenario = build(&mut r, file, plan);
    if r.violations.is_empty() {
        safety::check(&mut r, &scenario);
        obstacles::check_clearances(&mut r, &scenario);
    }
    if r.violations.is_empty() {
        Ok(scenario)
    } else {
        Err(r.violations)
    }
}

fn check_parameters(r: &mut Rules, f: &ScenarioFile) {
    // The name becomes the default output folder (out/<name>): it must stay a plain file name.
    let plain = f
        .name
        .chars()
        .all(|c| c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.'));
    r.check(
        !f.name.is_empty() && f.name.len() <= 100 && plain && !f.name.starts_with('.'),
        "name",
        &f.name,
        "must be a plain file name of 1 to 100 ASCII letters, digits, '-', '_' and '.', not starting with '.' (it names the output folder)",
    );
    check_simulation(r, &f.simulation);
    obstacles::check_numbers(r, &f.obstacles, f.dimension);
    check_sensing_and_gains(r, f);
    check_controller(r, f);
    for (field, value, rule) in f.plan.violations(f.dimension) {
        r.violations.push(Violation { field, value, rule });
    }
}

/// `[simulation]`: the step, the mission and the record period.
fn check_simulation(r: &mut Rules, sim: &SimulationSpec) {
    r.positive("simulation.dt", sim.dt);
    r.positive("simulation.duration", sim.duration);
    if sim.dt.is_finite() && sim.duration.is_finite() && sim.dt > 0.0 {
        r.check(
            sim.duration >= sim.dt,
            "simulation.duration",
            sim.duration,
            &format!("must be at least one step (dt = {})", sim.dt),
        );
        r.check(
            sim.duration / sim.dt <= 1e10,
            "simulation.duration",
            sim.duration,
            "must be at most 1e10 steps of dt",
        );
        let steps = sim.duration / sim.dt;
        let whole = steps.round();
        r.check(
            (steps - whole).abs() <= 1e-6 * whole.max(1.0),
            "simulation.duration",
            sim.duration,
            &format!(
                "must be a whole number of steps of dt = {} (it is {steps:.3} steps): {} or {}",
                sim.dt,
                whole.max(1.0) * sim.dt,
                (whole + 1.0) * sim.dt
            ),
        );
    }
    if let Some(p) = sim.record_period {
        r.check(
            p.is_finite() && p >= sim.dt,
            "simulation.record_period",
            p,
            &format!("must be finite and >= dt ({})", sim.dt),
        );
    }
    if let Some(p) = sim.rigidity_period {
        let row = sim.record_every() as f64 * sim.dt;
        let rows = p / row;
        r.check(
            p.is_finite() && rows >= 1.0 - 1e-9 && (rows - rows.round()).abs() <= 1e-6 * rows,
            "simulation.rigidity_period",
            p,
            &format!("must be a whole multiple of the record period ({row} s)"),
        );
    }
}

/// `[sensing]` and `[gains]`: the paper's thresholds and Theorem 3's gain conditions.
fn check_sensing_and_gains(r: &mut Rules, f: &ScenarioFile) {
    let s = &f.sensing;
    r.positive("sensing.lambda", s.lambda);
    r.check(
        s.delta_safe > 0.0 && s.delta_safe < s.lambda,
        "sensing.delta_safe",
        s.delta_safe,
        &format!("must satisfy 0 < delta_safe < lambda ({})", s.lambda),
    );
    r.check(
        s.eta > 0.0 && s.eta < s.r_crit(),
        "sensing.eta",
        s.eta,
        &format!(
            "must satisfy 0 < eta < R_crit = lambda - delta_safe ({})",
            s.r_crit()
        ),
    );
    r.check(
        s.nu_safe_deg > 0.0 && s.nu_safe_deg <= 90.0,
        "sensing.nu_safe_deg",
        s.nu_safe_deg,
        "must be in (0, 90] degrees",
    );
    r.check(
        s.hysteresis >= 0.0 && s.hysteresis < s.r_crit(),
        "sensing.hysteresis",
        s.hysteresis,
        &format!("must satisfy 0 <= hysteresis < R_crit ({})", s.r_crit()),
    );

    let g = &f.gains;
    r.check(
        g.kappa1 > 1.0 && g.kappa1.is_finite(),
        "gains.kappa1",
        g.kappa1,
        "must be > 1 (Theorem 3)",
    );
    r.check(
        g.kappa2 > 1.0 + g.kappa1 / 2.0 && g.kappa2.is_finite(),
        "gains.kappa2",
        g.kappa2,
        &format!(
            "must be > 1 + kappa1 / 2 = {} (Theorem 3)",
            1.0 + g.kappa1 / 2.0
        ),
    );
}

/// `[reach_cbf]`, `[controller]`, `[leader_tracking]` and `[input_bounds]`.
fn check_controller(r: &mut Rules, f: &ScenarioFile) {
    r.positive("reach_cbf.tau", f.reach_cbf.tau);
    r.check(
        f.reach_cbf.gamma_deg > 0.0 && f.reach_cbf.gamma_deg < 90.0,
        "reach_cbf.gamma_deg",
        f.reach_cbf.gamma_deg,
        "must be in (0, 90) degrees",
    );
    r.positive("controller.min_speed", f.controller.min_speed);
    r.positive(
        "controller.min_target_distance",
        f.controller.min_target_distance,
    );
    r.positive("leader_tracking.kp", f.leader_tracking.kp);
    r.positive("leader_tracking.kv", f.leader_tracking.kv);
    if let Some(b) = &f.input_bounds {
        if let Some(di) = &b.double_integrator {
            r.positive("input_bounds.double_integrator.max_accel", di.max_accel);
        }
        if let Some(dd) = &b.differential_drive {
            r.positive("input_bounds.differential_drive.max_accel", dd.max_accel);
            r.positive(
                "input_bounds.differential_drive.max_turn_rate",
                dd.max_turn_rate,
            );
        }
        if let Some(q) = &b.quadrotor {
            check_quadrotor(r, q);
        }
    }
    let quadrotors: Vec<u32> = f
        .agents
        .iter()
        .filter(|a| a.dynamics == DynamicsKind::Quadrotor)
        .map(|a| a.id)
        .collect();
    if !quadrotors.is_empty() && f.dimension != Dimension::Space {
        r.fail(
            "dimension",
            2,
            format!("agents {quadrotors:?} are quadrotors: they fly in space, dimension = 3"),
        );
    }
    if !quadrotors.is_empty() && f.input_bounds.as_ref().and_then(|b| b.quadrotor).is_none() {
        r.fail(
            "input_bounds.quadrotor",
            "none",
            format!("agents {quadrotors:?} are quadrotors: their mass, thrust and tilt limits (mass, max_thrust, max_tilt_deg) are needed"),
        );
    }
}

/// `[input_bounds.quadrotor]`: a vehicle that can hover, and a thrust set that holds hover
/// inside (the safe stop and the clamp rely on it).
fn check_quadrotor(r: &mut Rules, q: &QuadrotorBounds) {
    r.positive("input_bounds.quadrotor.mass", q.mass);
    let hover = q.mass * swarm_types::config::GRAVITY;
    r.check(
        q.max_thrust.is_finite() && q.max_thrust > hover,
        "input_bounds.quadrotor.max_thrust",
        q.max_thrust,
        &format!("must exceed the hover thrust m g = {hover:.4} N, or the vehicle cannot hold its height"),
    );
    r.check(
        q.min_thrust >= 0.0 && q.min_thrust < hover,
        "input_bounds.quadrotor.min_thrust",
        q.min_thrust,
        &format!("must satisfy 0 <= min_thrust < m g = {hover:.4} N"),
    );
    r.check(
        q.max_tilt_deg > 0.0 && q.max_tilt_deg < 90.0,
        "input_bounds.quadrotor.max_tilt_deg",
        q.max_tilt_deg,
        "must be in (0, 90) degrees",
    );
    let rim = q.max_thrust * q.max_tilt_deg.to_radians().cos();
    if q.max_tilt_deg > 0.0 && q.max_tilt_deg < 90.0 && q.min_thrust >= 0.0 {
        r.check(
            rim >= q.min_thrust,
            "input_bounds.quadrotor.min_thrust",
            q.min_thrust,
            &format!(
                "must be at most max_thrust cos(max_tilt) = {rim:.4} N, the lift at full tilt"
            ),
        );
    }
}

fn check_agents(r: &mut Rules, f: &ScenarioFile) {
    if f.agents.is_empty() {
        r.fail("agents", "[]", "a scenario needs agents");
        return;
    }
    let mut seen = HashSet::new();
    for (k, a) in f.agents.iter().enumerate() {
        if !seen.insert(a.id) {
            r.fail(format!("agents[{k}].id"), a.id, "ids must be unique");
        }
    }
    let ids: HashSet<u32> = f.agents.iter().map(|a| a.id).collect();
    let leaders = f.agents.iter().filter(|a| a.role == Role::Leader).count();
    r.check(
        leaders >= 2,
        "agents",
        format!("{leaders} leader(s)"),
        "needs at least 2 leaders: one cannot fix a bearing formation's scale (Lemma 1)",
    );
    let plan_v0 = f
        .plan
        .plan()
        .map_or(Vec3::zeros(), |p| p.sample(0.0).velocity);
    let dimension = f.dimension;
    for (k, a) in f.agents.iter().enumerate() {
        let at = |field: &str| format!("agents[{k}].{field}");
        r.vector(&at("desired"), &a.desired, dimension);
        if let Some(offset) = &a.initial_offset {
            r.vector(&at("initial_offset"), offset, dimension);
        }
        if let Some(v) = &a.initial_velocity {
            r.vector(&at("initial_velocity"), v, dimension);
        }
        if dimension == Dimension::Space && a.dynamics == DynamicsKind::DifferentialDrive {
            check_on_the_ground(r, k, a, f);
        }
        let v0 = a
            .initial_velocity
            .as_deref()
            .map_or(plan_v0, from_components);
        if a.dynamics == DynamicsKind::DifferentialDrive && v0.norm() < f.controller.min_speed {
            r.fail(
                at("initial_velocity"),
                &v0.as_slice()[..dimension.components()],
                format!(
                    "agent {}: a differential-drive robot needs an initial speed >= controller.min_speed ({}); h(v) is singular at rest",
                    a.id, f.controller.min_speed
                ),
            );
        }
        if let Some(refs) = a.references {
            if a.role == Role::Leader {
                r.fail(
                    at("references"),
                    refs,
                    format!("agent {} is a leader; leaders have no references", a.id),
                );
            }
            for id in refs {
                if !ids.contains(&id) {
                    r.fail(at("references"), refs, format!("agent {id} does not exist"));
                }
            }
            if refs[0] == refs[1] || refs.contains(&a.id) {
                r.fail(
                    at("references"),
                    refs,
                    "must name two distinct agents other than itself",
                );
            }
        }
    }
    for (k, d) in f.disturbances.iter().enumerate() {
        let at = |field: &str| format!("disturbances[{k}].{field}");
        r.check(
            ids.contains(&d.agent),
            &at("agent"),
            d.agent,
            "no agent has this id",
        );
        r.check(
            d.start.is_finite() && d.start >= 0.0,
            &at("start"),
            d.start,
            "must be finite and >= 0",
        );
        r.check(
            d.end.is_finite() && d.end > d.start,
            &at("end"),
            d.end,
            &format!("must be finite and > start ({})", d.start),
        );
        r.vector(&at("velocity"), &d.velocity, dimension);
        let ground = f
            .agents
            .iter()
            .any(|a| a.id == d.agent && a.dynamics == DynamicsKind::DifferentialDrive);
        if dimension == Dimension::Space && ground && d.velocity.get(2).is_some_and(|z| *z != 0.0) {
            r.fail(
                at("velocity"),
                &d.velocity,
                format!("agent {} drives on the ground: a disturbance of it has no vertical part (z = 0)", d.agent),
            );
        }
    }
}

/// A ground robot of a scenario in space: it starts, stays and is wanted on the ground (z = 0),
/// so the plan must keep the formation's height.
fn check_on_the_ground(r: &mut Rules, k: usize, a: &AgentSpec, f: &ScenarioFile) {
    let rule = format!(
        "agent {} is a differential drive: it drives on the ground, z = 0",
        a.id
    );
    let vertical =
        |v: &Option<Vec<f64>>| v.as_ref().and_then(|v| v.get(2)).is_some_and(|z| *z != 0.0);
    if a.desired.get(2).is_some_and(|z| *z != 0.0) {
        r.fail(format!("agents[{k}].desired"), &a.desired, rule.clone());
    }
    for (field, v) in [
        ("initial_offset", &a.initial_offset),
        ("initial_velocity", &a.initial_velocity),
    ] {
        if vertical(v) {
            r.fail(format!("agents[{k}].{field}"), v, rule.clone());
        }
    }
    let climbs = match &f.plan {
        crate::plan::PlanSpec::ConstantVelocity { velocity } => {
            velocity.get(2).is_some_and(|z| *z != 0.0)
        }
        crate::plan::PlanSpec::Waypoints { points, .. } => {
            points.iter().any(|p| p.get(2).is_some_and(|z| *z != 0.0))
        }
        crate::plan::PlanSpec::Circle { .. } => false,
    };
    if climbs {
        r.fail(
            "plan",
            format!("agent {} on the ground", a.id),
            "with ground robots (differential drives) in a formation in space the plan stays level (no z motion): they cannot follow it up",
        );
    }
}

/// Resolves agents (sorted by id), assigns references and checks the geometric assumptions.
fn build(r: &mut Rules, f: ScenarioFile, plan: Plan) -> Scenario {
    let plan_v0 = plan.sample(0.0).velocity;
    let mut specs = f.agents.clone();
    specs.sort_by_key(|a| a.id);
    let file_index: HashMap<u32, usize> = f
        .agents
        .iter()
        .enumerate()
        .map(|(k, a)| (a.id, k))
        .collect();
    let index: HashMap<u32, usize> = specs.iter().enumerate().map(|(k, a)| (a.id, k)).collect();
    let dimension = f.dimension;
    let desired: Vec<Vec3> = specs.iter().map(|a| from_components(&a.desired)).collect();
    let is_leader: Vec<bool> = specs.iter().map(|a| a.role == Role::Leader).collect();
    let planar: Vec<bool> = specs
        .iter()
        .map(|a| dimension == Dimension::Space && a.dynamics == DynamicsKind::DifferentialDrive)
        .collect();
    let pinned: Vec<Option<[usize; 2]>> = specs
        .iter()
        .map(|a| a.references.map(|p| [index[&p[0]], index[&p[1]]]))
        .collect();
    let field_of = |i: usize| format!("agents[{}]", file_index[&specs[i].id]);
    let s = f.sensing;
    let lambda = s.lambda;
    let range = SensingRange::new(lambda);

    check_leaders(r, &specs, &desired, &is_leader, range, dimension);

    let assignment = assign(&AssignmentInput {
        desired: &desired,
        is_leader: &is_leader,
        horizontal: &planar,
        pinned: &pinned,
        range,
        preferred_sin: s.nu_safe_deg.to_radians().sin(),
    });
    let assignment = match assignment {
        Ok(a) => a,
        Err(errors) => {
            report_assignment(r, errors, &specs, &field_of, lambda);
            vec![None; specs.len()]
        }
    };

    let initial: Vec<Vec3> = specs
        .iter()
        .zip(&desired)
        .map(|(a, p)| {
            p + a
                .initial_offset
                .as_deref()
                .map_or(Vec3::zeros(), from_components)
        })
        .collect();
    let followers: Vec<usize> = (0..specs.len()).filter(|&i| !is_leader[i]).collect();
    check_rigidity(r, &desired, &followers, &assignment, range, dimension);
    check_neighbour_capacity(r, &specs, &desired, &initial, range, dimension);

    let mut agents = Vec::with_capacity(specs.len());
    for (i, a) in specs.iter().enumerate() {
        let references = assignment[i].map(|asg| {
            let [j1, j2] = asg.references;
            // A ground robot in space steers by the bearings' horizontal directions.
            let offset = |j: usize| desired[j] - desired[i];
            let along = |j: usize| {
                if planar[i] {
                    horizontal(&offset(j))
                } else {
                    offset(j)
                }
            };
            let g = |j: usize| bearing(&along(j)).unwrap_or_else(Vec3::zeros);
            References {
                ids: [specs[j1].id, specs[j2].id],
                indices: [j1, j2],
                level: asg.level,
                desired_bearings: [g(j1), g(j2)],
                pinned: a.references.is_some(),
            }
        });
        if let (Some(refs), Some(asg)) = (&references, assignment[i]) {
            check_reference_geometry(
                r,
                &field_of(i),
                a.id,
                refs,
                asg.sin_angle,
                &desired,
                &initial,
                i,
                &f,
            );
        }
        agents.push(Agent {
            id: a.id,
            role: a.role,
            dynamics: a.dynamics,
            desired: desired[i],
            initial_position: initial[i],
            initial_velocity: a
                .initial_velocity
                .as_deref()
                .map_or(plan_v0, from_components),
            references,
        });
    }
    resolved(f, plan, agents)
}

/// Every reason the reference assignment failed, as violations naming the follower.
fn report_assignment(
    r: &mut Rules,
    errors: Vec<AssignmentError>,
    specs: &[AgentSpec],
    field_of: &dyn Fn(usize) -> String,
    lambda: f64,
) {
    for e in errors {
        match e {
            AssignmentError::NoReferencePair { follower } => r.fail(
                field_of(follower),
                format!("agent {}", specs[follower].id),
                format!(
                    "no two non-parallel lower-level neighbours within lambda ({lambda}) in the desired formation (Lemma 2 needs them)"
                ),
            ),
            AssignmentError::PinnedPairUnusable { follower, reason } => r.fail(
                format!("{}.references", field_of(follower)),
                specs[follower].references,
                reason,
            ),
        }
    }
}

/// The scenario as the runtime uses it, from the file's tables and the resolved agents.
fn resolved(f: ScenarioFile, plan: Plan, agents: Vec<Agent>) -> Scenario {
    Scenario {
        name: f.name,
        description: f.description,
        dimension: f.dimension,
        simulation: f.simulation,
        sensing: f.sensing,
        gains: f.gains,
        reach_cbf: f.reach_cbf,
        controller: f.controller,
        input_bounds: f.input_bounds.unwrap_or_default(),
        safety: f.safety,
        obstacles: obstacles::resolve(&f.obstacles, f.dimension),
        leader_tracking: f.leader_tracking,
        plan,
        agents,
        disturbances: f
            .disturbances
            .iter()
            .map(|d| Disturbance {
                agent: d.agent,
                start: d.start,
                end: d.end,
                velocity: from_components(&d.velocity),
            })
            .collect(),
    }
}

fn check_leaders(
    r: &mut Rules,
    specs: &[AgentSpec],
    desired: &[Vec3],
    is_leader: &[bool],
    range: SensingRange,
    dimension: Dimension,
) {
    let lambda = range.lambda();
    let leaders: Vec<usize> = (0..specs.len()).filter(|&i| is_leader[i]).collect();
    let pos: Vec<Vec3> = leaders.iter().map(|&i| desired[i]).collect();
    let edges = range.edges(&pos);
    if !is_bearing_rigid(&pos, &edges, dimension) {
        let ids: Vec<u32> = leaders.iter().map(|&i| specs[i].id).collect();
        r.fail(
            "agents (leaders)",
            ids,
            format!(
                "the leaders' subgraph of G(0) must be bearing rigid (Assumption 1): distinct desired positions, within lambda ({lambda}) of each other so that their bearings fix the formation"
            ),
        );
    }
}

fn check_rigidity(
    r: &mut Rules,
    desired: &[Vec3],
    followers: &[usize],
    assignment: &[Option<crate::references::Assignment>],
    range: SensingRange,
    dimension: Dimension,
) {
    if r.checks == Checks::AllButRigidity {
        return;
    }
    let mut monitor = RigidityMonitor::new(desired.len(), followers, dimension);
    let full = monitor.evaluate(desired, &range.edges(desired));
    if full.lost {
        r.fail(
            "agents (desired formation)",
            format!(
                "log10|det B_ff(0)| = {:.2}, lambda_min(B_ff(0)) = {:.3e}",
                full.log10_det, full.min_eigenvalue
            ),
            "det B_ff(0) must be non-zero: the desired formation's sensing graph is not infinitesimally bearing rigid (Assumption 1)",
        );
    }
    if assignment.iter().any(|a| a.is_some()) {
        let mut edges = Vec::new();
        for (i, a) in assignment.iter().enumerate() {
            if let Some(a) = a {
                edges.push((i, a.references[0]));
                edges.push((i, a.references[1]));
            }
        }
        // The reference graph is minimally rigid (two bearings per follower): its rank is what
        // counts, not its margin, which a deep chain of thousands of followers makes small.
        let refs = monitor.log10_det(desired, &edges);
        if !refs.is_finite() {
            r.fail(
                "agents (reference pairs)",
                format!("log10|det B^_ff(0)| = {refs:.2}"),
                "the reference subgraph must be bearing rigid on its own",
            );
        }
    }
}

fn check_neighbour_capacity(
    r: &mut Rules,
    specs: &[AgentSpec],
    desired: &[Vec3],
    initial: &[Vec3],
    range: SensingRange,
    dimension: Dimension,
) {
    let mut grid = SensingGrid::for_dimension(range, dimension);
    for (what, pos) in [("desired", desired), ("initial", initial)] {
        grid.rebuild(pos);
        for (i, spec) in specs.iter().enumerate() {
            let mut count = 0;
            grid.for_each_neighbour(pos, i, |_| count += 1);
            if count > MAX_NEIGHBOURS {
                r.fail(
                    format!("agents (agent {})", spec.id),
                    format!("{count} neighbours in the {what} formation"),
                    format!("at most {MAX_NEIGHBOURS} neighbours fit in one measurement"),
                );
            }
        }
    }
}

#[allow(clippy::too_many_arguments)]
fn check_reference_geometry(
    r: &mut Rules,
    field: &str,
    id: u32,
    refs: &References,
    sin_angle: f64,
    desired: &[Vec3],
    initial: &[Vec3],
    i: usize,
    f: &ScenarioFile,
) {
    let s = &f.sensing;
    let [j1, j2] = refs.indices;
    let d = (desired[j1] - desired[j2]).norm();
    if s.eta <= d / 2.0 {
        r.fail(
            "sensing.eta",
            s.eta,
            format!("must exceed half the desired distance between agent {id}'s references {:?} (d/2 = {:.4})", refs.ids, d / 2.0),
        );
    } else if f.controller.rigidity_maintenance {
        let apex = std::f64::consts::PI - 2.0 * (d / (2.0 * s.eta)).acos();
        let nu_safe = s.nu_safe_deg.to_radians();
        if apex.sin() <= nu_safe.sin() {
            r.fail(
                "sensing.eta",
                s.eta,
                format!(
                    "agent {id}'s rigidity-critical target subtends {:.2} deg at its references {:?}; it must exceed nu_safe ({} deg) or the target itself triggers r-mode",
                    apex.to_degrees(), refs.ids, s.nu_safe_deg
                ),
            );
        }
        if sin_angle < nu_safe.sin() {
            r.fail(
                format!("{field}.references"),
                refs.ids,
                format!(
                    "agent {id}'s references subtend {:.2} deg at its desired position, below nu_safe ({} deg): it could never leave r-mode",
                    sin_angle.asin().to_degrees(), s.nu_safe_deg
                ),
            );
        }
    }
    for (k, &j) in refs.indices.iter().enumerate() {
        let dist = (initial[j] - initial[i]).norm();
        if !SensingRange::new(s.lambda).reaches(dist) {
            r.fail(
                format!("{field}.initial_offset"),
                format!("{:.4} m to reference {}", dist, refs.ids[k]),
                format!(
                    "agent {id} must start within lambda ({}) of its references",
                    s.lambda
                ),
            );
        }
    }
}

#[cfg(test)]
mod tests;
