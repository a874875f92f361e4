//! The paper's three case studies: what each must show, from the shipped scenarios.

use integration_tests::shipped;
use orchestrator::sim::{simulate, SimulationOutput};
use swarm_model::scenario::QpSolverKind;
use swarm_model::Scenario;

#[path = "paper_cases/in_space.rs"]
mod in_space;

fn run(scenario: &Scenario) -> SimulationOutput {
    simulate(scenario, |_| {}).expect("controllers build")
}

fn switches(out: &SimulationOutput, id: u32) -> u64 {
    out.summary
        .followers
        .iter()
        .find(|f| f.id == id)
        .expect("follower")
        .mode_switches
}

#[test]
fn case_i_converges_without_ever_losing_a_reference() {
    let out = run(&shipped("paper-case-i.toml"));
    let s = &out.summary;
    assert!(
        s.final_formation_error_mean < 0.02,
        "{}",
        s.final_formation_error_mean
    );
    assert!(
        s.final_bearing_error_mean < 0.01,
        "{}",
        s.final_bearing_error_mean
    );
    assert!(
        s.reference_link_breaks.is_empty(),
        "{:?}",
        s.reference_link_breaks
    );
    assert!(s.max_reference_distance <= 1.9);
    assert!(s.rigidity_lost_intervals.is_empty());
    assert_eq!(s.ticks, 30_000);
}

#[test]
fn case_ii_breaks_link_7_4_and_loses_rigidity() {
    let out = run(&shipped("paper-case-ii.toml"));
    let s = &out.summary;
    assert!(
        s.reference_link_breaks
            .iter()
            .any(|b| b.follower == 7 && b.reference == 4),
        "{:?}",
        s.reference_link_breaks
    );
    assert!(s.min_log10_det_bff < -10.0, "{}", s.min_log10_det_bff);
    assert!(!s.rigidity_lost_intervals.is_empty());
    // Rigidity maintenance off: no follower ever leaves the bearing-guided target.
    assert!(s
        .followers
        .iter()
        .all(|f| f.mode_switches == 0 && f.rigidity_mode_ticks == 0));
    // Agent 7 dead-reckons the references it lost.
    assert!(
        s.followers
            .iter()
            .find(|f| f.id == 7)
            .unwrap()
            .stale_reference_ticks
            > 0
    );
}

#[test]
fn case_iii_keeps_every_reference_link_and_stays_rigid() {
    let out = run(&shipped("paper-case-iii.toml"));
    let s = &out.summary;
    assert!(
        s.reference_link_breaks.is_empty(),
        "{:?}",
        s.reference_link_breaks
    );
    assert!(s.min_log10_det_bff > -3.0, "{}", s.min_log10_det_bff);
    assert!(s.rigidity_lost_intervals.is_empty());
    assert!(
        s.final_formation_error_mean < 0.02,
        "{}",
        s.final_formation_error_mean
    );
    let seven = switches(&out, 7);
    assert!(seven > 0 && seven < 50, "agent 7 switched {seven} times");
}

#[test]
fn hysteresis_zero_is_the_papers_chattering_rule() {
    // With h = 0 agent 7 leaves r-mode the instant it is back inside R_crit: many more
    // switches than with the default h = 0.05, as the method notes report.
    let mut scenario = shipped("paper-case-iii.toml");
    let with_h = switches(&run(&scenario), 7);
    scenario.sensing.hysteresis = 0.0;
    let paper = switches(&run(&scenario), 7);
    assert!(
        paper > 3 * with_h,
        "h = 0: {paper} switches, h = 0.05: {with_h}"
    );
}

#[test]
fn clarabel_and_the_exact_projection_fly_the_same_formation() {
    let mut scenario = shipped("paper-case-iii.toml");
    scenario.controller.qp_solver = QpSolverKind::Clarabel;
    let a = run(&scenario);
    scenario.controller.qp_solver = QpSolverKind::Projection;
    let b = run(&scenario);
    assert_eq!(a.summary.qp.solves, b.summary.qp.solves);
    assert_eq!(switches(&a, 7), switches(&b, 7));
    let mut worst: f64 = 0.0;
    for (ra, rb) in a.series.rows.iter().zip(&b.series.rows) {
        for (x, y) in ra.iter().zip(rb) {
            worst = worst.max((x - y).abs());
        }
    }
    assert!(
        worst < 1e-5,
        "largest difference in the time series: {worst}"
    );
}

#[test]
fn leaders_started_on_the_plan_follow_it_exactly() {
    let scenario = shipped("paper-case-i.toml");
    let out = run(&scenario);
    let t = out.series.column("t").unwrap();
    for id in [1u32, 2] {
        let desired = scenario.agents[scenario.index_of(id).unwrap()].desired;
        let (x, y) = (
            out.series.column(&format!("x_{id}")).unwrap(),
            out.series.column(&format!("y_{id}")).unwrap(),
        );
        for row in &out.series.rows {
            let planned = desired + scenario.plan.sample(row[t]).offset;
            assert!(
                (row[x] - planned.x).abs() < 1e-9 && (row[y] - planned.y).abs() < 1e-9,
                "leader {id} off plan at t = {}",
                row[t]
            );
        }
    }
}

#[test]
fn a_circular_plan_with_input_bounds_is_tracked_and_stays_rigid() {
    let out = run(&shipped("circle-case-iii.toml"));
    let s = &out.summary;
    assert!(
        s.reference_link_breaks.is_empty(),
        "{:?}",
        s.reference_link_breaks
    );
    assert!(s.rigidity_lost_intervals.is_empty());
    // The followers' target velocity is the plan's velocity (no acceleration feed-forward):
    // on a circle they lag by millimetres.
    assert!(
        s.final_formation_error_mean < 0.02,
        "{}",
        s.final_formation_error_mean
    );
}

/// `text`'s scenario turned by `degrees` about the origin: every position, offset, velocity
/// and the plan (this scenario's circle starts along its heading).
fn turned(text: &str, degrees: f64) -> Scenario {
    let mut file: toml::Table = text.parse().expect("a TOML scenario");
    let (s, c) = degrees.to_radians().sin_cos();
    let turn = |v: &mut toml::Value| {
        let xy = v.as_array_mut().expect("a pair");
        let (x, y) = (xy[0].as_float().unwrap(), xy[1].as_float().unwrap());
        *v = toml::Value::Array(vec![(c * x - s * y).into(), (s * x + c * y).into()]);
    };
    for agent in file["agents"].as_array_mut().unwrap() {
        for key in ["desired", "initial_offset", "initial_velocity"] {
            if let Some(v) = agent.get_mut(key) {
                turn(v);
            }
        }
    }
    for d in file["disturbances"].as_array_mut().unwrap() {
        turn(&mut d["velocity"]);
    }
    let plan = file["plan"].as_table_mut().unwrap();
    assert_eq!(plan["kind"].as_str(), Some("circle"));
    let heading = plan["start_heading_deg"].as_float().unwrap();
    plan.insert("start_heading_deg".into(), (heading + degrees).into());
    Scenario::from_toml(&toml::to_string(&file).unwrap(), "turned").unwrap()
}

/// The largest distance over every row and agent between `a` turned by `degrees` and `b`.
fn largest_gap(
    scenario: &Scenario,
    a: &SimulationOutput,
    b: &SimulationOutput,
    degrees: f64,
) -> f64 {
    let (s, c) = degrees.to_radians().sin_cos();
    let mut gap: f64 = 0.0;
    for agent in &scenario.agents {
        let col = |o: &SimulationOutput, axis: &str| {
            o.series.column(&format!("{axis}_{}", agent.id)).unwrap()
        };
        let (ax, ay, bx, by) = (col(a, "x"), col(a, "y"), col(b, "x"), col(b, "y"));
        assert_eq!(a.series.rows.len(), b.series.rows.len());
        for (ra, rb) in a.series.rows.iter().zip(&b.series.rows) {
            let (x, y) = (c * ra[ax] - s * ra[ay], s * ra[ax] + c * ra[ay]);
            gap = gap.max((x - rb[bx]).hypot(y - rb[by]));
        }
    }
    gap
}

#[test]
fn a_norm_bound_is_the_same_in_every_frame_and_a_box_is_not() {
    // Case (iii) on the circle with a double integrator's bound that binds (0.3 m/s^2) and the
    // exact solver (Clarabel's answers on the cone are 1e-6 close, not 1e-12).
    let base = std::fs::read_to_string(integration_tests::shipped_path("circle-case-iii.toml"))
        .unwrap()
        .replace("duration = 60.0", "duration = 20.0")
        .replace("qp_solver = \"clarabel\"", "qp_solver = \"projection\"")
        .replace(
            "max_accel = 1.5, shape = \"box\"",
            "max_accel = 0.3, shape = \"box\"",
        );
    assert!(base.contains("max_accel = 0.3, shape = \"box\""));
    let degrees = 37.0;
    for shape in ["norm", "box"] {
        let text = base.replace("shape = \"box\"", &format!("shape = \"{shape}\""));
        let scenario = Scenario::from_toml(&text, "straight").unwrap();
        let straight = run(&scenario);
        let turned = run(&turned(&text, degrees));
        let gap = largest_gap(&scenario, &straight, &turned, degrees);
        if shape == "norm" {
            assert!(
                gap < 1e-9,
                "turned by {degrees} degrees, a norm bound flies {gap} m apart"
            );
        } else {
            assert!(
                gap > 1e-4,
                "a box bound per axis should fly differently turned: {gap} m"
            );
        }
    }
}
