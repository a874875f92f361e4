//! `generate --obstacles K`: obstacles where the followers will fly during the run, none where
//! a robot starts or is meant to be at the start, none near a leader's path, none within a
//! passage of another, and the `[safety]` table that keeps the robots off them.
//!
//! Each obstacle is drawn at a follower's desired position at a random time of the run, moved
//! by up to [`SCATTER`]: on the way of the formation, so without `[safety]` followers hit it.

use super::SplitMix;
use std::collections::HashMap;
use std::fmt::Write as _;
use swarm_model::obstacles::Obstacle;
use swarm_model::{Dimension, Scenario, Vec3};

/// The robots' radius and braking in the `[safety]` table written (m, m/s^2): the lattice
/// keeps robots 0.7 m apart at the start, and 1.0 m/s^2 is within the generated limits.
pub const AGENT_RADIUS: f64 = 0.15;
pub const BRAKING_ACCEL: f64 = 1.0;

/// Free distance kept beyond the obstacle's and the robot's radius from every start and
/// desired position (m).
const START_CLEARANCE: f64 = 0.15;
/// Free distance kept from every leader's path (m): leaders fly their plan, followers give way.
const LEADER_CLEARANCE: f64 = 0.5;
/// Free distance between two obstacles' bounding spheres (m): room for two robots abreast.
const PASSAGE: f64 = 1.0;
/// How far an obstacle is moved from the follower position it is drawn at (m, per axis).
const SCATTER: f64 = 0.5;
/// Draws per obstacle before the generator gives up.
const DRAWS_PER_OBSTACLE: usize = 400;
/// Spacing of the leader path samples (m of travel).
const PATH_STEP: f64 = 0.05;

/// Obstacles that could not all be placed.
#[derive(Debug, thiserror::Error)]
#[error("--obstacles {asked}: only {placed} fit where the followers fly in {duration} s (they keep {START_CLEARANCE} m from every start and {LEADER_CLEARANCE} m from the leaders' paths, {PASSAGE} m from each other); ask for fewer or a longer --duration-s")]
pub struct PlacementError {
    pub asked: usize,
    pub placed: usize,
    pub duration: f64,
}

/// A candidate with its bounding sphere (centre and radius), for the passage rule.
struct Placed {
    obstacle: Obstacle,
    centre: Vec3,
    bound: f64,
}

/// The positions every obstacle must keep clear of, bucketed in 1 m columns (the horizontal
/// cell only: a cylinder is unbounded in height, and the swarm is a few layers deep).
struct Occupied {
    cells: HashMap<[i64; 2], Vec<Vec3>>,
}

impl Occupied {
    fn new(points: impl Iterator<Item = Vec3>) -> Occupied {
        let mut cells: HashMap<[i64; 2], Vec<Vec3>> = HashMap::new();
        for p in points {
            cells.entry(cell(p)).or_default().push(p);
        }
        Occupied { cells }
    }

    /// The least distance from `o` to a point within `reach` of `centre` (infinity if none).
    fn nearest(&self, o: &Obstacle, centre: Vec3, reach: f64) -> f64 {
        let span = reach.ceil() as i64;
        let c = cell(centre);
        let mut nearest = f64::INFINITY;
        for dx in -span..=span {
            for dy in -span..=span {
                let Some(points) = self.cells.get(&[c[0] + dx, c[1] + dy]) else {
                    continue;
                };
                for p in points {
                    nearest = nearest.min(o.distance(*p));
                }
            }
        }
        nearest
    }
}

fn cell(p: Vec3) -> [i64; 2] {
    [p.x.floor() as i64, p.y.floor() as i64]
}

/// A random obstacle at `at`: a disc or a box in the plane, a sphere or a vertical cylinder in
/// space; with its bounding radius.
fn draw(rng: &mut SplitMix, at: Vec3, dimension: Dimension) -> (Obstacle, f64) {
    let uniform = |rng: &mut SplitMix, low: f64, high: f64| {
        low + (high - low) * 0.5 * (rng.symmetric() + 1.0)
    };
    let round = |x: f64| (x * 1e4).round() / 1e4;
    let at = at.map(round);
    match (dimension, rng.below(2)) {
        (Dimension::Plane, 0) => {
            let radius = round(uniform(rng, 0.15, 0.3));
            (Obstacle::Ball { centre: at, radius }, radius)
        }
        (Dimension::Space, 0) => {
            let radius = round(uniform(rng, 0.2, 0.4));
            (Obstacle::Ball { centre: at, radius }, radius)
        }
        (Dimension::Plane, _) => {
            let half = Vec3::new(uniform(rng, 0.1, 0.25), uniform(rng, 0.1, 0.25), 0.0).map(round);
            let obstacle = Obstacle::Box {
                min: at - half,
                max: at + half,
            };
            (obstacle, half.norm())
        }
        (Dimension::Space, _) => {
            let radius = round(uniform(rng, 0.1, 0.25));
            let axis = [at.x, at.y];
            (Obstacle::Cylinder { axis, radius }, radius)
        }
    }
}

/// `count` obstacles for the scenario `s` (resolved, without obstacles), as `[[obstacles]]`
/// tables.
pub fn place(s: &Scenario, count: usize, rng: &mut SplitMix) -> Result<String, PlacementError> {
    let duration = s.simulation.duration;
    let speed = s.plan.sample(0.0).velocity.norm().max(1e-3);
    let followers: Vec<usize> = (0..s.agents.len())
        .filter(|&i| !s.agents[i].is_leader())
        .collect();
    let starts = Occupied::new(
        s.agents
            .iter()
            .flat_map(|a| [a.initial_position, a.desired]),
    );
    // Every leader's desired position along its plan, one sample per PATH_STEP of travel (over
    // a lap at most: the plan is a circle).
    let lap = s.plan.period().unwrap_or(f64::INFINITY);
    let horizon = duration.min(lap);
    let samples = ((horizon * speed / PATH_STEP).ceil() as usize).max(1);
    let leader_paths = Occupied::new(s.agents.iter().filter(|a| a.is_leader()).flat_map(|a| {
        (0..=samples)
            .map(move |k| a.desired + s.plan.sample(horizon * k as f64 / samples as f64).offset)
    }));
    let space = s.dimension == Dimension::Space;
    let mut placed: Vec<Placed> = Vec::with_capacity(count);
    for _ in 0..count * DRAWS_PER_OBSTACLE {
        if placed.len() == count || followers.is_empty() {
            break;
        }
        let follower = &s.agents[followers[rng.below(followers.len() as u64) as usize]];
        // Late enough that the start is clear, early enough that the followers get there.
        let t = horizon * (0.1 + 0.7 * 0.5 * (rng.symmetric() + 1.0));
        let scatter = Vec3::new(
            rng.symmetric(),
            rng.symmetric(),
            if space { 0.5 * rng.symmetric() } else { 0.0 },
        ) * SCATTER;
        let at = follower.desired + s.plan.sample(t).offset + scatter;
        let (obstacle, bound) = draw(rng, at, s.dimension);
        let clear_of_starts = {
            let keep = AGENT_RADIUS + START_CLEARANCE;
            starts.nearest(&obstacle, at, bound + keep) >= keep
        };
        // A cylinder is unbounded in height: its distance in the horizontal plane counts, which
        // `distance` already takes.
        let clear_of_leaders =
            leader_paths.nearest(&obstacle, at, bound + LEADER_CLEARANCE) >= LEADER_CLEARANCE;
        let apart = placed.iter().all(|p| {
            let gap = match (&obstacle, &p.obstacle) {
                (Obstacle::Cylinder { .. }, _) | (_, Obstacle::Cylinder { .. }) => {
                    (at - p.centre).xy().norm()
                }
                _ => (at - p.centre).norm(),
            };
            gap >= bound + p.bound + PASSAGE
        });
        if clear_of_starts && clear_of_leaders && apart {
            placed.push(Placed {
                obstacle,
                centre: at,
                bound,
            });
        }
    }
    if placed.len() < count {
        return Err(PlacementError {
            asked: count,
            placed: placed.len(),
            duration,
        });
    }
    let mut t = String::new();
    for p in &placed {
        let _ = writeln!(t, "[[obstacles]]\n{}", table(&p.obstacle, space));
    }
    Ok(t)
}

/// The TOML fields of one obstacle.
fn table(o: &Obstacle, space: bool) -> String {
    let components = if space { 3 } else { 2 };
    let v = |p: &Vec3| super::vector(&p.as_slice()[..components]);
    match o {
        Obstacle::Ball { centre, radius } => format!(
            "kind = \"{}\"\ncentre = {}\nradius = {radius}",
            if space { "sphere" } else { "disc" },
            v(centre)
        ),
        Obstacle::Cylinder { axis, radius } => format!(
            "kind = \"cylinder\"\ncentre = {}\nradius = {radius}",
            super::vector(axis)
        ),
        Obstacle::Box { min, max } => {
            format!("kind = \"box\"\nmin = {}\nmax = {}", v(min), v(max))
        }
    }
}

/// The `[safety]` table of a generated swarm.
pub fn safety_table() -> String {
    format!("[safety]\nagent_radius = {AGENT_RADIUS}\nbraking_accel = {BRAKING_ACCEL}\n")
}
