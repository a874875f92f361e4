//! Collision avoidance between robots (`[safety]`): encounters that collide without it keep two
//! radii with it, in the plane and in space; what loading refuses.

use integration_tests::{orchestrator, scratch, shipped};
use orchestrator::generate::{generate, SwarmSpec};
use orchestrator::sim::{simulate, SimulationOutput};
use swarm_model::{Dimension, Scenario};

const RADIUS: f64 = 0.2;

/// The followers' dynamics in an encounter (the leaders are double integrators), with the
/// bounds table it needs.
#[derive(Clone, Copy)]
struct Fleet {
    dynamics: &'static str,
    bounds: &'static str,
}

const DOUBLE_INTEGRATORS: Fleet = Fleet {
    dynamics: "double-integrator",
    bounds: "",
};
const DIFFERENTIAL_DRIVES: Fleet = Fleet {
    dynamics: "differential-drive",
    bounds: "differential_drive = { max_accel = 2.0, max_turn_rate = 3.0 }\n",
};
/// Crazyflie-class, as quadrotor-case-iii: 5.6 m/s^2 in every direction from hover.
const QUADROTORS: Fleet = Fleet {
    dynamics: "quadrotor",
    bounds:
        "quadrotor = { mass = 0.032, max_thrust = 0.6, min_thrust = 0.05, max_tilt_deg = 35.0 }\n",
};

/// An encounter of double integrators (see [`encounter_of`]) with `obstacles` (TOML `[[obstacles]]` tables) in the way.
fn among_obstacles(
    dimension: u32,
    followers: &[([f64; 3], [f64; 3])],
    safety: bool,
    obstacles: &str,
) -> Scenario {
    encounter_of(DOUBLE_INTEGRATORS, dimension, followers, safety, obstacles)
}

/// Leaders 1 and 2 hold still; each follower (of `fleet`) starts where another is meant to be,
/// so their paths cross. `followers` are `(desired, initial)` pairs; `safety` adds the table.
fn encounter_of(
    fleet: Fleet,
    dimension: u32,
    followers: &[([f64; 3], [f64; 3])],
    safety: bool,
    obstacles: &str,
) -> Scenario {
    let text = scenario_text(fleet, dimension, followers, safety, obstacles);
    Scenario::from_toml(&text, "encounter").unwrap_or_else(|e| panic!("{e}\n{text}"))
}

/// The text of [`encounter_of`].
fn scenario_text(
    fleet: Fleet,
    dimension: u32,
    followers: &[([f64; 3], [f64; 3])],
    safety: bool,
    obstacles: &str,
) -> String {
    let v = |p: [f64; 3]| {
        let c: Vec<String> = p[..dimension as usize]
            .iter()
            .map(|x| format!("{x:.3}"))
            .collect();
        format!("[{}]", c.join(", "))
    };
    let zero = [0.0; 3];
    let mut text = format!(
        "name = \"encounter\"\ndimension = {dimension}\n\
         [simulation]\ndt = 0.001\nduration = 30.0\n\
         [sensing]\nlambda = 1.9\ndelta_safe = 0.15\neta = 1.45\nnu_safe_deg = 15.0\nhysteresis = 0.05\n\
         [gains]\nkappa1 = 1.5\nkappa2 = 2.5\n\
         [reach_cbf]\ntau = 1.0\ngamma_deg = 5.0\n\
         [controller]\nqp_solver = \"projection\"\n\
         [input_bounds]\ndouble_integrator = {{ max_accel = 2.0 }}\n{}\
         [plan]\nkind = \"constant-velocity\"\nvelocity = {}\n\
         [[agents]]\nid = 1\nrole = \"leader\"\ndesired = {}\n\
         [[agents]]\nid = 2\nrole = \"leader\"\ndesired = {}\n",
        fleet.bounds,
        v(zero),
        v([-0.6, 0.0, 0.0]),
        v([0.6, 0.0, 0.0]),
    );
    for (k, (desired, initial)) in followers.iter().enumerate() {
        let offset = [0, 1, 2].map(|c| initial[c] - desired[c]);
        // A differential drive needs a speed to steer: it starts towards its place.
        let way = [0, 1, 2].map(|c| -offset[c]);
        let length = way.iter().map(|x| x * x).sum::<f64>().sqrt();
        let velocity = match fleet.dynamics {
            "differential-drive" => way.map(|x| 0.1 * x / length),
            _ => zero,
        };
        text += &format!(
            "[[agents]]\nid = {}\nrole = \"follower\"\ndynamics = \"{}\"\ndesired = {}\ninitial_offset = {}\ninitial_velocity = {}\n",
            k + 3,
            fleet.dynamics,
            v(*desired),
            v(offset),
            v(velocity)
        );
    }
    if safety {
        text += &format!("[safety]\nagent_radius = {RADIUS}\nbraking_accel = 1.5\n");
    }
    text += obstacles;
    text
}

fn run(s: &Scenario) -> SimulationOutput {
    simulate(s, |_| {}).expect("controllers build")
}

/// The same encounter without and with `[safety]`: without, two robots come within two radii;
/// with, none does. The summary of the run with safety, for more checks.
fn collides_without_and_is_kept_apart_with(
    dimension: u32,
    followers: &[([f64; 3], [f64; 3])],
) -> SimulationOutput {
    fleet_collides_without_and_is_kept_apart_with(DOUBLE_INTEGRATORS, dimension, followers)
}

/// [`collides_without_and_is_kept_apart_with`] for followers of `fleet`.
fn fleet_collides_without_and_is_kept_apart_with(
    fleet: Fleet,
    dimension: u32,
    followers: &[([f64; 3], [f64; 3])],
) -> SimulationOutput {
    let off = run(&encounter_of(fleet, dimension, followers, false, ""));
    let closest = off.summary.safety.min_distance.expect("the robots meet");
    assert!(closest < 2.0 * RADIUS, "without safety: {closest} m");
    let on = run(&encounter_of(fleet, dimension, followers, true, ""));
    let s = &on.summary.safety;
    let closest = s.min_distance.expect("the robots meet");
    assert!(closest >= 2.0 * RADIUS, "with safety: {closest} m ({s:?})");
    assert_eq!(s.violation_ticks, 0, "{s:?}");
    assert!(s.max_constraints > 0);
    // Each agent's nearest distance is a column of the time series, never below two radii.
    let nearest = on.series.column("nearest_3").expect("nearest_3");
    assert!(on.series.rows.iter().all(|r| r[nearest] >= 2.0 * RADIUS));
    on
}

#[test]
fn two_robots_head_on_in_the_plane_pass_each_other_two_radii_apart() {
    // 3 and 4 swap ends of a line above the leaders' base, nearly head on.
    collides_without_and_is_kept_apart_with(
        2,
        &[
            ([-0.9, 1.0, 0.0], [0.95, 1.0, 0.0]),
            ([0.9, 1.0, 0.0], [-0.95, 1.03, 0.0]),
        ],
    );
}

#[test]
fn four_robots_crossing_in_the_plane_keep_two_radii() {
    // A square above the base: each follower starts at the corner across from its own, so all
    // four paths cross in the middle.
    collides_without_and_is_kept_apart_with(
        2,
        &[
            ([-0.45, 0.8, 0.0], [0.5, 1.5, 0.0]),
            ([0.45, 0.8, 0.0], [-0.4, 1.5, 0.0]),
            ([-0.45, 1.5, 0.0], [0.45, 0.85, 0.0]),
            ([0.45, 1.5, 0.0], [-0.5, 0.8, 0.0]),
        ],
    );
}

/// Two followers of `fleet` head on in space: they collide without `[safety]`; with it they pass
/// (keeping right) instead of stopping nose to nose, never brake, and the formation forms.
fn head_on_in_space_pass_and_form(fleet: Fleet) {
    let on = fleet_collides_without_and_is_kept_apart_with(
        fleet,
        3,
        &[
            ([0.0, 0.8, 0.6], [0.05, -0.8, 0.6]),
            ([0.0, -0.8, 0.6], [-0.05, 0.8, 0.6]),
        ],
    );
    let s = &on.summary;
    assert_eq!(s.safety.brakes, 0);
    assert!(
        s.final_formation_error_mean < 1e-3,
        "{}",
        s.final_formation_error_mean
    );
}

#[test]
fn two_robots_head_on_in_space_pass_each_other_two_radii_apart_and_form() {
    head_on_in_space_pass_and_form(DOUBLE_INTEGRATORS);
}

#[test]
fn two_differential_drives_head_on_keep_two_radii() {
    // The barrier on (a, omega) through the input map; they pass, slowly untangling after.
    fleet_collides_without_and_is_kept_apart_with(
        DIFFERENTIAL_DRIVES,
        2,
        &[
            ([-0.9, 1.0, 0.0], [0.95, 1.0, 0.0]),
            ([0.9, 1.0, 0.0], [-0.95, 1.03, 0.0]),
        ],
    );
}

#[test]
fn two_quadrotors_head_on_keep_two_radii_and_form() {
    // The exact solver in the ball the thrust set delivers from hover.
    head_on_in_space_pass_and_form(QUADROTORS);
}

#[test]
fn loading_refuses_what_safety_cannot_keep() {
    let text = |extra: &str, start: &str| {
        format!(
            "name = \"bad\"\n[simulation]\ndt = 0.001\nduration = 1.0\n\
             [sensing]\nlambda = 1.9\ndelta_safe = 0.15\neta = 1.45\nnu_safe_deg = 15.0\n\
             [gains]\nkappa1 = 1.5\nkappa2 = 2.5\n[reach_cbf]\ntau = 1.0\ngamma_deg = 5.0\n\
             [input_bounds]\ndouble_integrator = {{ max_accel = 2.0 }}\n\
             [plan]\nkind = \"constant-velocity\"\nvelocity = [0.0, 0.0]\n\
             [[agents]]\nid = 1\nrole = \"leader\"\ndesired = [-0.6, 0.0]\n\
             [[agents]]\nid = 2\nrole = \"leader\"\ndesired = [0.6, 0.0]\n\
             [[agents]]\nid = 3\nrole = \"follower\"\ndesired = [0.0, 1.0]\ninitial_offset = {start}\n\
             {extra}"
        )
    };
    let refused = |extra: &str, start: &str, field: &str, words: &str| {
        let e = Scenario::from_toml(&text(extra, start), "bad").expect_err("refused");
        let message = e.to_string();
        assert!(
            message.contains(field) && message.contains(words),
            "{message}"
        );
    };
    // Wider than half the closest desired distance (the leaders, 1.2 m apart).
    refused(
        "[safety]\nagent_radius = 0.7\nbraking_accel = 1.0\n",
        "[0.0, 0.0]",
        "safety.agent_radius",
        "agents 1 and 2 are meant to fly 1.2000 m apart",
    );
    // A robot starting within two radii of a leader: refused with both ids.
    refused(
        "[safety]\nagent_radius = 0.2\nbraking_accel = 1.0\n",
        "[-0.6, -0.9]",
        "initial_position",
        "agents 1 and 3 start 0.1000 m apart",
    );
    // Braking harder than the input limit allows.
    refused(
        "[safety]\nagent_radius = 0.2\nbraking_accel = 3.0\n",
        "[0.0, 0.0]",
        "safety.braking_accel",
        "input limit delivers against its velocity (2 m/s^2)",
    );
    refused(
        "[safety]\nagent_radius = -0.2\nbraking_accel = 1.0\n",
        "[0.0, 0.0]",
        "safety.agent_radius",
        "finite number > 0",
    );
}

/// A follower whose straight way to its place crosses an obstacle: without `[safety]` it flies
/// into it; with it, it keeps its radius and gets there.
fn goes_around(dimension: u32, follower: ([f64; 3], [f64; 3]), obstacle: &str) {
    let off = run(&among_obstacles(dimension, &[follower], false, obstacle));
    let into = off
        .summary
        .safety
        .min_obstacle_distance
        .expect("an obstacle");
    assert!(into < RADIUS, "without safety: {into} m");
    let on = run(&among_obstacles(dimension, &[follower], true, obstacle));
    let s = &on.summary.safety;
    let clearance = s.min_obstacle_distance.expect("an obstacle");
    assert!(clearance >= RADIUS, "with safety: {clearance} m ({s:?})");
    assert_eq!((s.obstacle_violation_ticks, s.brakes), (0, 0), "{s:?}");
    assert!(
        on.summary.final_formation_error_mean < 0.02,
        "{}",
        on.summary.final_formation_error_mean
    );
}

#[test]
fn a_robot_goes_around_a_disc_and_a_box_in_the_plane() {
    // Above the leaders' base, an obstacle on the straight way up to the follower's place.
    let way = ([0.0, 1.3, 0.0], [0.05, 0.5, 0.0]);
    goes_around(
        2,
        way,
        "[[obstacles]]\nkind = \"disc\"\ncentre = [0.0, 0.9]\nradius = 0.1\n",
    );
    goes_around(
        2,
        way,
        "[[obstacles]]\nkind = \"box\"\nmin = [-0.08, 0.82]\nmax = [0.08, 0.98]\n",
    );
}

#[test]
fn a_robot_goes_around_a_sphere_and_a_cylinder_in_space() {
    let way = ([0.0, 1.3, 0.5], [0.05, 0.5, 0.5]);
    let sphere = "[[obstacles]]\nkind = \"sphere\"\ncentre = [0.0, 0.9, 0.5]\nradius = 0.1\n";
    goes_around(3, way, sphere);
    let cylinder = "[[obstacles]]\nkind = \"cylinder\"\ncentre = [0.0, 0.9]\nradius = 0.1\n";
    goes_around(3, way, cylinder);
}

#[test]
fn obstacles_that_overlap_or_sit_on_a_robot_or_a_leaders_path_are_refused() {
    let follower = [([0.0, 1.0, 0.0], [0.05, -1.0, 0.0])];
    let refused = |obstacles: &str, field: &str, words: &str| {
        let text = scenario_text(DOUBLE_INTEGRATORS, 2, &follower, true, obstacles);
        let message = Scenario::from_toml(&text, "t")
            .expect_err("refused")
            .to_string();
        assert!(
            message.contains(field) && message.contains(words),
            "{message}"
        );
    };
    let disc = |x: f64, y: f64, r: f64| {
        format!("[[obstacles]]\nkind = \"disc\"\ncentre = [{x}, {y}]\nradius = {r}\n")
    };
    refused(
        &(disc(0.0, 0.3, 0.1) + &disc(0.15, 0.3, 0.1)),
        "obstacles[1]",
        "overlaps obstacles[0] (ball)",
    );
    refused(
        &disc(0.05, -1.1, 0.1),
        "agents[2].initial_position",
        "agent 3 starts",
    );
    refused(
        &disc(0.0, 1.1, 0.05),
        "agents[2].desired",
        "agent 3's desired position",
    );
    refused(&disc(-0.6, 0.0, 0.1), "agents[0]", "leader 1's plan passes");
    refused(
        "[[obstacles]]\nkind = \"sphere\"\ncentre = [0.0, 0.5]\nradius = 0.1\n",
        "obstacles[0].kind",
        "a sphere belongs in space",
    );
    refused(
        "[[obstacles]]\nkind = \"box\"\nmin = [0.1, 0.4]\nmax = [0.0, 0.5]\n",
        "obstacles[0].max",
        "must exceed min",
    );
}

#[test]
fn require_safe_passes_a_safe_run_and_needs_a_radius() {
    let dir = scratch("require-safe");
    let follower = [([0.0, 1.3, 0.0], [0.05, 0.5, 0.0])];
    let disc = "[[obstacles]]\nkind = \"disc\"\ncentre = [0.0, 0.9]\nradius = 0.1\n";
    let safe = dir.join("safe.toml");
    std::fs::write(
        &safe,
        scenario_text(DOUBLE_INTEGRATORS, 2, &follower, true, disc),
    )
    .unwrap();
    let run = |path: &std::path::Path, out: &str| {
        orchestrator()
            .arg("sim")
            .arg(path)
            .args(["--no-plots", "-q", "--require-safe", "--out"])
            .arg(dir.join(out))
            .output()
            .unwrap()
    };
    let passed = run(&safe, "safe");
    assert!(
        passed.status.success(),
        "{}",
        String::from_utf8_lossy(&passed.stderr)
    );
    let bare = dir.join("bare.toml");
    std::fs::write(
        &bare,
        scenario_text(DOUBLE_INTEGRATORS, 2, &follower, false, disc),
    )
    .unwrap();
    let refused = run(&bare, "bare");
    let why = String::from_utf8_lossy(&refused.stderr);
    assert!(
        !refused.status.success() && why.contains("has no [safety] table"),
        "{why}"
    );
}

/// No tick with two robots inside two radii or a robot inside its radius of an obstacle.
fn assert_never_inside_a_radius(safety: &swarm_world::recorder::SafetySummary) {
    assert_eq!(
        (safety.violation_ticks, safety.obstacle_violation_ticks),
        (0, 0),
        "{safety:?}"
    );
}

#[test]
fn case_iii_squeezes_through_a_gap_narrower_than_itself_and_recovers() {
    let out = run(&shipped("gap-case-iii.toml"));
    let s = &out.summary;
    let safety = &s.safety;
    assert_never_inside_a_radius(safety);
    // The outer followers gave way: their straight paths cross the discs, and they passed
    // beside them, between one and two and a half radii from them.
    let nearest = safety.min_obstacle_distance.expect("discs");
    assert!((0.1..0.25).contains(&nearest), "{nearest} m ({safety:?})");
    assert!(
        s.rigidity_lost_intervals.is_empty(),
        "{:?}",
        s.rigidity_lost_intervals
    );
    assert!(
        s.reference_link_breaks.is_empty(),
        "{:?}",
        s.reference_link_breaks
    );
    assert!(
        s.final_formation_error_mean < 1e-3,
        "{}",
        s.final_formation_error_mean
    );
}

/// A generated swarm among generated obstacles: the scenario with its `[safety]` and the same
/// without it.
fn generated_among_obstacles(agents: usize, seed: u64, dimension: Dimension) -> [Scenario; 2] {
    let text = generate(&SwarmSpec {
        agents,
        leaders: 2,
        seed,
        duration: 20.0,
        solver: "projection".into(),
        dimension,
        safety: false,
        obstacles: agents / 3,
    })
    .unwrap_or_else(|e| panic!("generate {agents} agents, seed {seed}: {e}"));
    let on = Scenario::from_toml(&text, "generated").expect("a valid scenario");
    let off = Scenario {
        safety: None,
        ..on.clone()
    };
    [on, off]
}

#[test]
fn generated_swarms_among_obstacles_collide_without_safety_and_never_with_it() {
    for dimension in [Dimension::Plane, Dimension::Space] {
        for (agents, seed) in [(12, 3), (16, 11), (24, 29), (32, 47), (48, 5), (64, 71)] {
            let [on, off] = generated_among_obstacles(agents, seed, dimension);
            let radius = on.safety.expect("[safety]").agent_radius;
            let case = format!("{agents} agents, seed {seed}, {dimension:?}");
            let bare = run(&off).summary.safety;
            let hit = bare.min_obstacle_distance.expect("obstacles");
            assert!(
                hit < radius,
                "{case}: without safety {hit} m from an obstacle"
            );
            let s = run(&on).summary.safety;
            assert_eq!(s.violation_ticks, 0, "{case}: {s:?}");
            assert_eq!(s.obstacle_violation_ticks, 0, "{case}: {s:?}");
            assert!(
                s.min_obstacle_distance.expect("obstacles") >= radius,
                "{case}: {s:?}"
            );
            assert!(
                s.min_distance.expect("pairs") >= 2.0 * radius,
                "{case}: {s:?}"
            );
        }
    }
}

#[test]
fn sixty_four_quadrotors_fly_through_a_forest_and_close_the_formation_behind_it() {
    let forest = shipped("aerial-forest.toml");
    let out = run(&forest);
    let s = &out.summary;
    let safety = &s.safety;
    assert_never_inside_a_radius(safety);
    let radius = forest.safety.expect("[safety]").agent_radius;
    assert!(safety.min_obstacle_distance.expect("trunks") >= radius);
    // Followers gave way around the trunks (tens of centimetres off their places), but the
    // formation stayed rigid and closed again behind the forest.
    assert!(
        s.rigidity_lost_intervals.is_empty(),
        "{:?}",
        s.rigidity_lost_intervals
    );
    assert!(
        s.max_agent_formation_error > 0.3,
        "{}",
        s.max_agent_formation_error
    );
    assert!(
        s.final_formation_error_mean < 0.01,
        "{}",
        s.final_formation_error_mean
    );
    // Without [safety] the same flight goes through the trunks.
    let bare = run(&Scenario {
        safety: None,
        ..forest
    });
    let hit = bare.summary.safety.min_obstacle_distance.expect("trunks");
    assert!(hit < radius, "without safety: {hit} m");
}
