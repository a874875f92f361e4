//! The method in space tied to the paper: its planar cases embedded in space fly the planar
//! trajectories, the aerial case behaves as cases (ii)/(iii) do, and a formation in space is
//! the same problem in every frame and under every labelling.

use super::run;
use integration_tests::shipped_path;
use orchestrator::sim::SimulationOutput;
use swarm_model::{Scenario, Vec3};

fn read(name: &str) -> String {
    std::fs::read_to_string(shipped_path(name)).unwrap()
}

/// Applies `f` to every vector of a scenario file: agents' desired positions, offsets and
/// velocities, disturbances, and a constant-velocity plan's velocity.
fn each_vector(file: &mut toml::Table, f: &mut dyn FnMut(&mut Vec<toml::Value>)) {
    let mut apply = |v: &mut toml::Value| f(v.as_array_mut().expect("a vector"));
    for agent in file["agents"].as_array_mut().unwrap() {
        for key in ["desired", "initial_offset", "initial_velocity"] {
            if let Some(v) = agent.get_mut(key) {
                apply(v);
            }
        }
    }
    if let Some(ds) = file.get_mut("disturbances") {
        for d in ds.as_array_mut().unwrap() {
            apply(&mut d["velocity"]);
        }
    }
    let plan = file["plan"].as_table_mut().unwrap();
    assert_eq!(plan["kind"].as_str(), Some("constant-velocity"));
    apply(&mut plan["velocity"]);
}

/// A planar scenario as a scenario in space, every vector with `z = 0`.
fn embedded(text: &str) -> Scenario {
    let mut file: toml::Table = text.parse().unwrap();
    each_vector(&mut file, &mut |v| v.push(0.0.into()));
    file.insert("dimension".into(), 3.into());
    Scenario::from_toml(&toml::to_string(&file).unwrap(), "embedded").unwrap()
}

fn position(out: &SimulationOutput, row: usize, id: u32, axes: &[&str]) -> Vec<f64> {
    axes.iter()
        .map(|axis| {
            let c = out.series.column(&format!("{axis}_{id}")).unwrap();
            out.series.rows[row][c]
        })
        .collect()
}

#[test]
fn each_paper_case_embedded_in_space_flies_the_planar_trajectories() {
    for case in [
        "paper-case-i.toml",
        "paper-case-ii.toml",
        "paper-case-iii.toml",
    ] {
        let text = read(case);
        let plane = Scenario::from_toml(&text, case).unwrap();
        let space = embedded(&text);
        let (a, b) = (run(&plane), run(&space));
        assert_eq!(a.series.rows.len(), b.series.rows.len());
        let (mut gap, mut height): (f64, f64) = (0.0, 0.0);
        for row in 0..a.series.rows.len() {
            for agent in &plane.agents {
                let xy = position(&a, row, agent.id, &["x", "y"]);
                let xyz = position(&b, row, agent.id, &["x", "y", "z"]);
                gap = gap.max((xy[0] - xyz[0]).hypot(xy[1] - xyz[1]));
                height = height.max(xyz[2].abs());
            }
        }
        assert!(
            gap < 1e-9,
            "{case}: the planar trajectories differ by {gap} m in space"
        );
        assert_eq!(height, 0.0, "{case}: the formation left the plane");
        let (s, t) = (&a.summary, &b.summary);
        for (f, g) in s.followers.iter().zip(&t.followers) {
            assert_eq!((f.id, f.mode_switches), (g.id, g.mode_switches), "{case}");
        }
        let breaks = |o: &SimulationOutput| -> Vec<(u32, u32, i64)> {
            o.summary
                .reference_link_breaks
                .iter()
                .map(|b| (b.follower, b.reference, (b.t * 1e3).round() as i64))
                .collect()
        };
        assert_eq!(breaks(&a), breaks(&b), "{case}");
        assert_eq!(
            s.rigidity_lost_intervals.len(),
            t.rigidity_lost_intervals.len(),
            "{case}: {:?} vs {:?}",
            s.rigidity_lost_intervals,
            t.rigidity_lost_intervals
        );
        for (p, q) in s
            .rigidity_lost_intervals
            .iter()
            .zip(&t.rigidity_lost_intervals)
        {
            // The monitor in space holds z too (each in-plane bearing fixes it): the margin
            // differs, so the instants rigidity is judged lost may differ by a row.
            assert!(
                (p[0] - q[0]).abs() <= 0.011 && (p[1] - q[1]).abs() <= 0.011,
                "{case}: {p:?} vs {q:?}"
            );
        }
    }
}

/// The run kept rigidity and every reference link, and converged (mean error under 1 cm).
fn assert_rigid_and_converged(out: &SimulationOutput, what: &str) {
    let s = &out.summary;
    assert!(
        s.rigidity_lost_intervals.is_empty(),
        "{what}: {:?}",
        s.rigidity_lost_intervals
    );
    assert!(
        s.reference_link_breaks.is_empty(),
        "{what}: {:?}",
        s.reference_link_breaks
    );
    assert!(
        s.final_formation_error_mean < 0.01,
        "{what}: {}",
        s.final_formation_error_mean
    );
}

#[test]
fn the_aerial_case_keeps_rigidity_with_maintenance_and_loses_it_without() {
    let text = read("aerial-case-iii.toml");
    let on = run(&Scenario::from_toml(&text, "on").unwrap());
    assert_rigid_and_converged(&on, "maintenance on");
    let s = &on.summary;
    let seven = s.followers.iter().find(|f| f.id == 7).unwrap();
    assert!(seven.mode_switches > 0, "agent 7 must have used r-mode");
    let off_text = text.replace(
        "rigidity_maintenance = true",
        "rigidity_maintenance = false",
    );
    let off = run(&Scenario::from_toml(&off_text, "off").unwrap());
    assert!(!off.summary.rigidity_lost_intervals.is_empty());
    assert!(off
        .summary
        .reference_link_breaks
        .iter()
        .any(|b| b.follower == 7));
    // The formation is genuinely in space: the followers keep their heights apart.
    let last = on.series.rows.len() - 1;
    let z = |id| position(&on, last, id, &["z"])[0];
    assert!(z(3) - z(4) > 0.4, "3 at {} and 4 at {}", z(3), z(4));
}

/// A rotation from a unit quaternion `(w, x, y, z)`.
fn rotation(q: [f64; 4]) -> nalgebra::Rotation3<f64> {
    let q = nalgebra::Quaternion::new(q[0], q[1], q[2], q[3]);
    nalgebra::UnitQuaternion::from_quaternion(q).to_rotation_matrix()
}

#[test]
fn a_formation_in_space_is_the_same_under_any_rotation_and_relabelling() {
    // The exact solver, so that equal problems give equal answers to round-off (Clarabel's
    // answers on the ball are 1e-6 close); the ball bound does not depend on the frame.
    let text = read("aerial-case-iii.toml")
        .replace("qp_solver = \"clarabel\"", "qp_solver = \"projection\"")
        .replace("duration = 30.0", "duration = 12.0");
    let base = Scenario::from_toml(&text, "base").unwrap();
    let straight = run(&base);
    // Rotations chosen by a fixed generator; ids relabelled by a permutation and a shift.
    let mut seed = 0x9e37_79b9_7f4a_7c15u64;
    let mut draw = || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    };
    for _ in 0..3 {
        let r = rotation([draw(), draw(), draw(), draw()]);
        let relabel = |id: i64| 100 + (id * 5) % 11;
        let mut file: toml::Table = text.parse().unwrap();
        each_vector(&mut file, &mut |v| {
            let p = Vec3::from_fn(|k, _| v[k].as_float().unwrap());
            *v = (r * p).iter().map(|&x| x.into()).collect();
        });
        for agent in file["agents"].as_array_mut().unwrap() {
            let id = agent["id"].as_integer().unwrap();
            agent
                .as_table_mut()
                .unwrap()
                .insert("id".into(), relabel(id).into());
        }
        for d in file["disturbances"].as_array_mut().unwrap() {
            let id = d["agent"].as_integer().unwrap();
            d.as_table_mut()
                .unwrap()
                .insert("agent".into(), relabel(id).into());
        }
        let turned = Scenario::from_toml(&toml::to_string(&file).unwrap(), "turned").unwrap();
        let out = run(&turned);
        let mut gap: f64 = 0.0;
        for row in 0..straight.series.rows.len() {
            for agent in &base.agents {
                let p = position(&straight, row, agent.id, &["x", "y", "z"]);
                let q = position(
                    &out,
                    row,
                    relabel(i64::from(agent.id)) as u32,
                    &["x", "y", "z"],
                );
                let expected = r * Vec3::new(p[0], p[1], p[2]);
                gap = gap.max((expected - Vec3::new(q[0], q[1], q[2])).norm());
            }
        }
        assert!(
            gap < 1e-9,
            "rotated and relabelled, the swarm flies {gap} m apart"
        );
        let (s, t) = (&straight.summary, &out.summary);
        assert_eq!(s.rigidity_lost_intervals, t.rigidity_lost_intervals);
        assert!((s.min_log10_det_bff - t.min_log10_det_bff).abs() < 1e-9);
        assert_eq!(s.reference_link_breaks.len(), t.reference_link_breaks.len());
        let switches = |o: &SimulationOutput| -> u64 {
            o.summary.followers.iter().map(|f| f.mode_switches).sum()
        };
        assert_eq!(switches(&straight), switches(&out));
    }
}

#[test]
fn vectors_of_the_wrong_length_and_a_fourth_dimension_are_refused_by_name() {
    let text = read("aerial-case-iii.toml");
    let four = text.replace("dimension = 3", "dimension = 4");
    let e = format!("{:?}", Scenario::from_toml(&four, "four").unwrap_err());
    assert!(
        e.contains("dimension = 4: must be 2 (the plane) or 3 (space)"),
        "{e}"
    );
    let mixed = text.replace("desired = [0.00, 2.30, 1.00]", "desired = [0.00, 2.30]");
    let e = format!("{:?}", Scenario::from_toml(&mixed, "mixed").unwrap_err());
    assert!(
        e.contains("agents[6].desired") && e.contains("must have 3 components (dimension = 3)"),
        "{e}"
    );
    let planar = read("paper-case-iii.toml")
        .replace("desired = [0.00, 2.30]", "desired = [0.00, 2.30, 1.0]");
    let e = format!("{:?}", Scenario::from_toml(&planar, "planar").unwrap_err());
    assert!(e.contains("must have 2 components (dimension = 2)"), "{e}");
    // Leaders that cannot fix the formation: both at one point (no bearing between them).
    let stacked = text.replace(
        "desired = [0.30, 0.00, 1.00]",
        "desired = [-0.30, 0.00, 1.00]",
    );
    let e = format!(
        "{:?}",
        Scenario::from_toml(&stacked, "stacked").unwrap_err()
    );
    assert!(
        e.contains("agents (leaders)") && e.contains("bearing rigid"),
        "{e}"
    );
    let climbing = text.replace("velocity = [0.2, 0.0, 0.0]", "velocity = [0.2]");
    let e = format!("{:?}", Scenario::from_toml(&climbing, "plan").unwrap_err());
    assert!(e.contains("plan.velocity"), "{e}");
}

#[test]
fn quadrotors_fly_the_aerial_case_within_their_thrust_and_tilt() {
    let text = read("quadrotor-case-iii.toml");
    let out = run(&Scenario::from_toml(&text, "quadrotors").unwrap());
    assert_rigid_and_converged(&out, "quadrotors");
    assert_eq!(out.summary.inputs_outside_limit, 0);
    // Just above the hover thrust (0.314 N) the limit binds, and still holds at every tick.
    let weak = text.replace("max_thrust = 0.6 ", "max_thrust = 0.34");
    assert_ne!(weak, text);
    let out = run(&Scenario::from_toml(&weak, "weak").unwrap());
    assert!(
        out.summary.inputs_at_limit > 100,
        "{}",
        out.summary.inputs_at_limit
    );
    assert_eq!(out.summary.inputs_outside_limit, 0);
    // The exact solver (bisection on the multiplier) flies the same formation as Clarabel.
    let exact = text.replace("qp_solver = \"clarabel\"", "qp_solver = \"projection\"");
    let e = run(&Scenario::from_toml(&exact, "exact").unwrap());
    assert_eq!(e.summary.inputs_outside_limit, 0);
    assert_rigid_and_converged(&e, "quadrotors, exact solver");
}

#[test]
fn a_quadrotor_that_cannot_hover_or_tilts_too_far_or_lives_in_the_plane_is_refused() {
    let text = read("quadrotor-case-iii.toml");
    let refused = |text: &str| format!("{:?}", Scenario::from_toml(text, "t").unwrap_err());
    let e = refused(&text.replace("max_thrust = 0.6 ", "max_thrust = 0.3 "));
    assert!(
        e.contains("input_bounds.quadrotor.max_thrust") && e.contains("hover thrust"),
        "{e}"
    );
    let e = refused(&text.replace("max_tilt_deg = 35.0", "max_tilt_deg = 90.0"));
    assert!(
        e.contains("input_bounds.quadrotor.max_tilt_deg") && e.contains("(0, 90)"),
        "{e}"
    );
    let e = refused(&text.replace("[input_bounds.quadrotor]", "[input_bounds.unused]"));
    assert!(
        e.contains("unknown field") || e.contains("input_bounds"),
        "{e}"
    );
    let planar = read("paper-case-iii.toml").replace(
        "dynamics = \"double-integrator\"\ndesired = [-0.55, 0.80]",
        "dynamics = \"quadrotor\"\ndesired = [-0.55, 0.80]",
    );
    let e = refused(&planar);
    assert!(
        e.contains("quadrotors: they fly in space, dimension = 3"),
        "{e}"
    );
}

/// `aerial-case-iii.toml` lowered, with agents 5 and 6 as ground robots (differential drives at
/// z = 0): the leaders fly 0.3 m up, 3 and 4 at 0.55 m, 7 at 0.8 m, 8 at 0.3 m.
fn air_and_ground() -> String {
    let text = read("aerial-case-iii.toml");
    let mixed = [
        (
            "desired = [-0.30, 0.00, 1.00]",
            "desired = [-0.30, 0.00, 0.30]",
        ),
        (
            "desired = [0.30, 0.00, 1.00]",
            "desired = [0.30, 0.00, 0.30]",
        ),
        (
            "desired = [-0.55, -0.80, 0.75]",
            "dynamics = \"differential-drive\"\ndesired = [-0.55, -0.80, 0.0]",
        ),
        (
            "desired = [0.55, -0.80, 1.25]",
            "dynamics = \"differential-drive\"\ndesired = [0.55, -0.80, 0.0]",
        ),
        (
            "desired = [0.00, -2.30, 1.00]",
            "desired = [0.00, -2.30, 0.30]",
        ),
        (
            "desired = [-0.55, 0.80, 1.25]",
            "desired = [-0.55, 0.80, 0.55]",
        ),
        (
            "desired = [0.55, 0.80, 0.75]",
            "desired = [0.55, 0.80, 0.55]",
        ),
        (
            "desired = [0.00, 2.30, 1.00]",
            "desired = [0.00, 2.30, 0.80]",
        ),
    ]
    .iter()
    .fold(text.clone(), |t, (a, b)| t.replace(a, b));
    assert_eq!(mixed.matches("differential-drive").count(), 2);
    mixed
}

#[test]
fn ground_robots_drive_on_the_ground_beside_the_fliers() {
    let scenario = Scenario::from_toml(&air_and_ground(), "mixed").unwrap();
    let out = run(&scenario);
    assert_rigid_and_converged(&out, "air and ground");
    for row in 0..out.series.rows.len() {
        for id in [5, 6] {
            assert_eq!(
                position(&out, row, id, &["z"])[0],
                0.0,
                "agent {id} left the ground"
            );
        }
    }
    // A ground robot wanted in the air, or pushed up, is refused by name.
    let flying = air_and_ground().replace(
        "desired = [-0.55, -0.80, 0.0]",
        "desired = [-0.55, -0.80, 0.5]",
    );
    let e = format!("{:?}", Scenario::from_toml(&flying, "t").unwrap_err());
    assert!(
        e.contains("agents[4].desired") && e.contains("drives on the ground"),
        "{e}"
    );
}
