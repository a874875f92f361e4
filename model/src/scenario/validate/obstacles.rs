//! `[[obstacles]]`: shapes that fit the dimension, sound numbers, no two overlapping, and none
//! over a robot's start, a desired position or a leader's path.

use super::Rules;
use crate::geometry::Vec3;
use crate::obstacles::Obstacle;
use crate::scenario::{Dimension, ObstacleSpec, Scenario};

/// Shapes, lengths and numbers, before anything is built of them.
pub(super) fn check_numbers(r: &mut Rules, specs: &[ObstacleSpec], dimension: Dimension) {
    let n = dimension.components();
    for (k, spec) in specs.iter().enumerate() {
        let field = |name: &str| format!("obstacles[{k}].{name}");
        let length = |r: &mut Rules, name: &str, v: &[f64], want: usize| {
            r.check(
                v.len() == want && v.iter().all(|x| x.is_finite()),
                &field(name),
                v,
                &format!("must be {want} finite numbers"),
            );
        };
        match spec {
            ObstacleSpec::Sphere { centre, radius } | ObstacleSpec::Disc { centre, radius } => {
                let (space, kind) = match spec {
                    ObstacleSpec::Sphere { .. } => (true, "sphere"),
                    _ => (false, "disc"),
                };
                r.check(
                    space == (dimension == Dimension::Space),
                    &field("kind"),
                    kind,
                    "a sphere belongs in space (dimension = 3), a disc in the plane",
                );
                length(r, "centre", centre, n);
                r.positive(&field("radius"), *radius);
            }
            ObstacleSpec::Cylinder { centre, radius } => {
                r.check(
                    dimension == Dimension::Space,
                    &field("kind"),
                    "cylinder",
                    "a cylinder belongs in space (dimension = 3); in the plane use a disc",
                );
                length(r, "centre", centre, 2);
                r.positive(&field("radius"), *radius);
            }
            ObstacleSpec::Box { min, max } => {
                length(r, "min", min, n);
                length(r, "max", max, n);
                r.check(
                    min.len() != max.len() || min.iter().zip(max).all(|(a, b)| a < b),
                    &field("max"),
                    max,
                    &format!("must exceed min = {min:?} on every axis"),
                );
            }
        }
    }
}

/// The obstacles in space (a planar one at `z = 0`, a planar box unbounded in `z`).
pub(super) fn resolve(specs: &[ObstacleSpec], dimension: Dimension) -> Vec<Obstacle> {
    let point = |v: &[f64], unbounded: f64| {
        Vec3::new(
            v.first().copied().unwrap_or(0.0),
            v.get(1).copied().unwrap_or(0.0),
            v.get(2).copied().unwrap_or(unbounded),
        )
    };
    let z_unbounded = |sign: f64| {
        if dimension == Dimension::Plane {
            sign * f64::INFINITY
        } else {
            0.0
        }
    };
    specs
        .iter()
        .map(|spec| match spec {
            ObstacleSpec::Sphere { centre, radius } | ObstacleSpec::Disc { centre, radius } => {
                Obstacle::Ball {
                    centre: point(centre, 0.0),
                    radius: *radius,
                }
            }
            ObstacleSpec::Cylinder { centre, radius } => Obstacle::Cylinder {
                axis: [centre[0], centre[1]],
                radius: *radius,
            },
            ObstacleSpec::Box { min, max } => Obstacle::Box {
                min: point(min, z_unbounded(-1.0)),
                max: point(max, z_unbounded(1.0)),
            },
        })
        .collect()
}

/// No two obstacles overlap; none comes within a robot's radius (`[safety]`'s, else none) of a
/// robot's start, of a desired position, or of a leader's desired path over the mission.
pub(super) fn check_clearances(r: &mut Rules, s: &Scenario) {
    let obstacles = &s.obstacles;
    for (a, first) in obstacles.iter().enumerate() {
        for (b, second) in obstacles.iter().enumerate().skip(a + 1) {
            if first.overlaps(second) {
                r.fail(
                    format!("obstacles[{b}]"),
                    second.kind(),
                    format!(
                        "overlaps obstacles[{a}] ({}): obstacles must be apart",
                        first.kind()
                    ),
                );
            }
        }
    }
    let margin = s.safety.map_or(0.0, |safety| safety.agent_radius);
    let near = |p: Vec3| {
        obstacles
            .iter()
            .enumerate()
            .find(|(_, o)| o.distance(p) <= margin)
            .map(|(k, o)| (k, o.kind(), o.distance(p)))
    };
    for (i, agent) in s.agents.iter().enumerate() {
        if let Some((k, kind, d)) = near(agent.initial_position) {
            r.fail(
                format!("agents[{i}].initial_position"),
                agent.initial_position.as_slice(),
                format!("agent {} starts {d:.4} m from obstacles[{k}] ({kind}), within its radius {margin} m", agent.id),
            );
        }
        if let Some((k, kind, d)) = near(agent.desired) {
            r.fail(
                format!("agents[{i}].desired"),
                agent.desired.as_slice(),
                format!("agent {}'s desired position is {d:.4} m from obstacles[{k}] ({kind}), within its radius {margin} m", agent.id),
            );
        }
    }
    check_leader_paths(r, s, margin);
}

/// Every leader's desired position along the plan, every 10 ms of the mission (or every step).
fn check_leader_paths(r: &mut Rules, s: &Scenario, margin: f64) {
    if s.obstacles.is_empty() {
        return;
    }
    let step = s.simulation.dt.max(0.01);
    let samples = (s.simulation.duration / step).ceil() as usize;
    for (i, leader) in s.agents.iter().enumerate().filter(|(_, a)| a.is_leader()) {
        let crossing = (0..=samples).find_map(|k| {
            let t = (k as f64 * step).min(s.simulation.duration);
            let p = leader.desired + s.plan.sample(t).offset;
            s.obstacles
                .iter()
                .position(|o| o.distance(p) <= margin)
                .map(|o| (t, o))
        });
        if let Some((t, k)) = crossing {
            r.fail(
                format!("agents[{i}]"),
                leader.id,
                format!("leader {}'s plan passes within its radius {margin} m of obstacles[{k}] ({}) at t = {t:.2} s", leader.id, s.obstacles[k].kind()),
            );
        }
    }
}
