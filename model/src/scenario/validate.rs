//! Every rule a scenario must satisfy before it can run: the paper's assumptions (two
//! leaders, rigid leader subgraph, `det B_ff(0) != 0`, gain conditions, the `eta` range) and
//! the runtime's own limits. All violations are collected, not just the first.

use super::*;
use crate::geometry::{bearing, is_bearing_rigid};
use crate::messages::MAX_NEIGHBOURS;
use crate::references::{assign, AssignmentError, AssignmentInput};
use crate::rigidity::RigidityMonitor;
use crate::sensing::{SensingGrid, SensingRange};
use std::collections::{HashMap, HashSet};

struct Rules {
    violations: Vec<Violation>,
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
}

fn v2(a: [f64; 2]) -> Vec2 {
    Vec2::new(a[0], a[1])
}

pub(super) fn resolve(file: ScenarioFile) -> Result<Scenario, Vec<Violation>> {
    let mut r = Rules {
        violations: Vec::new(),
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
    check_sensing_and_gains(r, f);
    check_controller(r, f);
    for (field, value, rule) in f.plan.violations() {
        r.violations.push(Violation {
            field,
            value,
            rule: rule.to_string(),
        });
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
        .map_or(Vec2::zeros(), |p| p.sample(0.0).velocity);
    for (k, a) in f.agents.iter().enumerate() {
        let at = |field: &str| format!("agents[{k}].{field}");
        r.finite(&at("desired"), &a.desired);
        r.finite(&at("initial_offset"), &a.initial_offset);
        if let Some(v) = a.initial_velocity {
            r.finite(&at("initial_velocity"), &v);
        }
        let v0 = a.initial_velocity.map(v2).unwrap_or(plan_v0);
        if a.dynamics == DynamicsKind::DifferentialDrive && v0.norm() < f.controller.min_speed {
            r.fail(
                at("initial_velocity"),
                [v0.x, v0.y],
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
        r.finite(&at("velocity"), &d.velocity);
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
    let desired: Vec<Vec2> = specs.iter().map(|a| v2(a.desired)).collect();
    let is_leader: Vec<bool> = specs.iter().map(|a| a.role == Role::Leader).collect();
    let pinned: Vec<Option<[usize; 2]>> = specs
        .iter()
        .map(|a| a.references.map(|p| [index[&p[0]], index[&p[1]]]))
        .collect();
    let field_of = |i: usize| format!("agents[{}]", file_index[&specs[i].id]);
    let s = f.sensing;
    let lambda = s.lambda;
    let range = SensingRange::new(lambda);

    check_leaders(r, &specs, &desired, &is_leader, range);

    let assignment = assign(&AssignmentInput {
        desired: &desired,
        is_leader: &is_leader,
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

    let initial: Vec<Vec2> = specs
        .iter()
        .map(|a| v2(a.desired) + v2(a.initial_offset))
        .collect();
    let followers: Vec<usize> = (0..specs.len()).filter(|&i| !is_leader[i]).collect();
    check_rigidity(r, &desired, &followers, &assignment, range);
    check_neighbour_capacity(r, &specs, &desired, &initial, range);

    let mut agents = Vec::with_capacity(specs.len());
    for (i, a) in specs.iter().enumerate() {
        let references = assignment[i].map(|asg| {
            let [j1, j2] = asg.references;
            let g = |j: usize| bearing(&(desired[j] - desired[i])).unwrap_or_else(Vec2::zeros);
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
            initial_velocity: a.initial_velocity.map(v2).unwrap_or(plan_v0),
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
        simulation: f.simulation,
        sensing: f.sensing,
        gains: f.gains,
        reach_cbf: f.reach_cbf,
        controller: f.controller,
        input_bounds: f.input_bounds.unwrap_or_default(),
        leader_tracking: f.leader_tracking,
        plan,
        agents,
        disturbances: f.disturbances,
    }
}

fn check_leaders(
    r: &mut Rules,
    specs: &[AgentSpec],
    desired: &[Vec2],
    is_leader: &[bool],
    range: SensingRange,
) {
    let lambda = range.lambda();
    let leaders: Vec<usize> = (0..specs.len()).filter(|&i| is_leader[i]).collect();
    let pos: Vec<Vec2> = leaders.iter().map(|&i| desired[i]).collect();
    let edges = range.edges(&pos);
    if !is_bearing_rigid(&pos, &edges) {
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
    desired: &[Vec2],
    followers: &[usize],
    assignment: &[Option<crate::references::Assignment>],
    range: SensingRange,
) {
    let mut monitor = RigidityMonitor::new(desired.len(), followers);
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
        let refs = monitor.evaluate(desired, &edges);
        if !refs.log10_det.is_finite() {
            r.fail(
                "agents (reference pairs)",
                format!("log10|det B^_ff(0)| = {:.2}", refs.log10_det),
                "the reference subgraph must be bearing rigid on its own",
            );
        }
    }
}

fn check_neighbour_capacity(
    r: &mut Rules,
    specs: &[AgentSpec],
    desired: &[Vec2],
    initial: &[Vec2],
    range: SensingRange,
) {
    let mut grid = SensingGrid::new(range);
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
    desired: &[Vec2],
    initial: &[Vec2],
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
