//! How close the robots came: the smallest distance between two robots over the run, each
//! agent's nearest neighbour at every tick and, with `[safety]`, the ticks with a pair inside two
//! radii and what the robots' filters did (relaxations of the reach-CBF, braking).

use serde::{Deserialize, Serialize};
use swarm_model::messages::Command;
use swarm_model::obstacles::{Obstacle, ObstacleGrid};
use swarm_model::Vec3;

/// `report.json`'s `safety`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SafetySummary {
    /// Smallest distance between two sensing neighbours over the run (m); none when no two
    /// robots were ever in range of each other.
    pub min_distance: Option<f64>,
    /// The pair's ids and when.
    pub min_distance_pair: [u32; 2],
    pub min_distance_time: f64,
    /// With `[safety]`: two radii, and the ticks on which some pair was closer.
    pub contact_distance: Option<f64>,
    pub violation_ticks: u64,
    /// Agent-ticks whose reach-CBF half-space was relaxed so that the barriers held.
    pub reach_relaxations: u64,
    /// Agent-ticks on which no input in the limit met the barriers and the robot braked.
    pub brakes: u64,
    /// Most barrier half-spaces one QP held.
    pub max_constraints: u32,
    /// Smallest distance from a robot's centre to an obstacle within its sensing range over the
    /// run (m), which robot, which obstacle (its index in the scenario) and when; none when no
    /// robot ever came within range of one.
    pub min_obstacle_distance: Option<f64>,
    pub min_obstacle_agent: u32,
    pub min_obstacle: usize,
    pub min_obstacle_time: f64,
    /// With `[safety]`: ticks on which a robot was within its radius of an obstacle.
    pub obstacle_violation_ticks: u64,
    /// The fastest two sensing neighbours closed on each other (m/s, along the line between
    /// them), and a robot on an obstacle in its sensing range (towards its nearest point): what
    /// a stale command can cost in distance (`runtime.margin.collision`).
    #[serde(default)]
    pub max_closing_speed: f64,
    #[serde(default)]
    pub max_obstacle_closing_speed: f64,
}

impl SafetySummary {
    /// What broke the `[safety]` radius, in words; none when nothing did (or without it).
    pub fn violation(&self) -> Option<String> {
        let contact = self.contact_distance?;
        let mut broken = Vec::new();
        if self.violation_ticks > 0 {
            let [a, b] = self.min_distance_pair;
            broken.push(format!(
                "two robots came within two radii ({contact} m) on {} ticks, closest {:.4} m ({a} and {b} at t = {:.3} s)",
                self.violation_ticks,
                self.min_distance.unwrap_or(0.0),
                self.min_distance_time
            ));
        }
        if self.obstacle_violation_ticks > 0 {
            broken.push(format!(
                "a robot came within its radius ({} m) of an obstacle on {} ticks, closest {:.4} m (agent {}, obstacles[{}] at t = {:.3} s)",
                contact / 2.0,
                self.obstacle_violation_ticks,
                self.min_obstacle_distance.unwrap_or(0.0),
                self.min_obstacle_agent,
                self.min_obstacle,
                self.min_obstacle_time
            ));
        }
        (!broken.is_empty()).then(|| broken.join("; "))
    }
}

/// The radius broken on a tick after one on which it held: the event a recording logs and
/// keeps a black box of.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Breach {
    /// Two robots closer than two radii.
    Pair {
        ids: [u32; 2],
        distance: f64,
        contact: f64,
    },
    /// A robot closer than its radius to obstacle `obstacle` (its index in the scenario).
    Obstacle {
        agent: u32,
        obstacle: usize,
        kind: &'static str,
        distance: f64,
        radius: f64,
    },
}

impl core::fmt::Display for Breach {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Breach::Pair {
                ids,
                distance,
                contact,
            } => write!(
                f,
                "safety: agents {} and {} {distance:.4} m apart, inside two radii ({contact} m)",
                ids[0], ids[1]
            ),
            Breach::Obstacle {
                agent,
                obstacle,
                kind,
                distance,
                radius,
            } => write!(
                f,
                "safety: agent {agent} {distance:.4} m from obstacles[{obstacle}] ({kind}), inside its radius ({radius} m)"
            ),
        }
    }
}

/// Tracks the figures of [`SafetySummary`] tick by tick.
#[derive(Clone, Debug)]
pub struct SafetyTracker {
    pub summary: SafetySummary,
    /// Each agent's distance to its nearest sensed neighbour this tick (infinite with none).
    pub nearest: Vec<f64>,
    /// What began this tick: a pair inside two radii, a robot inside an obstacle's margin.
    pub breaches: [Option<Breach>; 2],
    obstacles: Vec<Obstacle>,
    /// The obstacles within the sensing range of each point: farther ones are neither closed
    /// on nor the closest.
    grid: ObstacleGrid,
    radius: Option<f64>,
    range: f64,
    pair_violated: bool,
    obstacle_violated: bool,
}

impl SafetyTracker {
    /// For `agents` among `obstacles` sensed within `range`, robots of `radius` when `[safety]`
    /// gives one.
    pub fn new(
        agents: usize,
        obstacles: &[Obstacle],
        range: f64,
        radius: Option<f64>,
    ) -> SafetyTracker {
        SafetyTracker {
            summary: SafetySummary {
                contact_distance: radius.map(|r| 2.0 * r),
                ..SafetySummary::default()
            },
            nearest: vec![f64::INFINITY; agents],
            breaches: [None; 2],
            obstacles: obstacles.to_vec(),
            grid: ObstacleGrid::new(obstacles, range),
            radius,
            range,
            pair_violated: false,
            obstacle_violated: false,
        }
    }

    /// One tick's positions, velocities and sensed edges (every pair closer than the range is
    /// an edge).
    pub fn observe(
        &mut self,
        t: f64,
        ids: &[u32],
        (positions, velocities): (&[Vec3], &[Vec3]),
        edges: &[(usize, usize)],
    ) {
        // Squared distances along the edges, one square root per robot after: the order of
        // `min` does not change under the (monotone) root, nor does a closing speed's
        // comparison under squaring when both sides are positive.
        self.nearest.fill(f64::INFINITY);
        let mut closest = f64::INFINITY;
        let mut pair = (0, 0);
        let mut fastest = self.summary.max_closing_speed;
        let mut fastest_squared = fastest * fastest;
        let mut fastest_edge = None;
        // The edges come sorted by their first end: its nearest distance is kept in a register
        // over its run of edges rather than stored and reloaded at each.
        for run in edges.chunk_by(|a, b| a.0 == b.0) {
            let i = run[0].0;
            let (pi, vi) = (positions[i], velocities[i]);
            let mut nearest_i = self.nearest[i];
            for &(_, j) in run {
                let dp = pi - positions[j];
                let d2 = dp.norm_squared();
                nearest_i = nearest_i.min(d2);
                self.nearest[j] = self.nearest[j].min(d2);
                if d2 < closest {
                    closest = d2;
                    pair = (i, j);
                }
                let approach = -dp.dot(&(vi - velocities[j]));
                if d2 > 0.0 && approach > 0.0 && approach * approach > fastest_squared * d2 {
                    fastest_squared = approach * approach / d2;
                    fastest_edge = Some(approach / d2.sqrt());
                }
            }
            self.nearest[i] = nearest_i;
        }
        if let Some(speed) = fastest_edge {
            fastest = fastest.max(speed);
        }
        self.summary.max_closing_speed = fastest;
        for d in &mut self.nearest {
            *d = d.sqrt();
        }
        let closest = closest.sqrt();
        let s = &mut self.summary;
        if closest.is_finite() && s.min_distance.is_none_or(|m| closest < m) {
            s.min_distance = Some(closest);
            s.min_distance_pair = [ids[pair.0], ids[pair.1]];
            s.min_distance_time = t;
        }
        let violated = s.contact_distance.filter(|&c| closest < c);
        if violated.is_some() {
            s.violation_ticks += 1;
        }
        self.breaches[0] = match violated {
            Some(contact) if !self.pair_violated => Some(Breach::Pair {
                ids: [ids[pair.0], ids[pair.1]],
                distance: closest,
                contact,
            }),
            _ => None,
        };
        self.pair_violated = violated.is_some();
        self.observe_obstacles(t, ids, positions, velocities);
    }

    fn observe_obstacles(&mut self, t: f64, ids: &[u32], positions: &[Vec3], velocities: &[Vec3]) {
        if self.obstacles.is_empty() {
            return;
        }
        let mut closest = (f64::INFINITY, 0, 0);
        let mut closing = self.summary.max_obstacle_closing_speed;
        for (i, &p) in positions.iter().enumerate() {
            for &k in self.grid.near(p) {
                let k = k as usize;
                let towards = self.obstacles[k].nearest_point(p) - p;
                let d = towards.norm();
                if d > self.range {
                    continue;
                }
                if d < closest.0 {
                    closest = (d, i, k);
                }
                if d > 0.0 {
                    closing = closing.max(velocities[i].dot(&towards) / d);
                }
            }
        }
        self.summary.max_obstacle_closing_speed = closing;
        let s = &mut self.summary;
        let (d, i, k) = closest;
        if d.is_finite() && s.min_obstacle_distance.is_none_or(|m| d < m) {
            s.min_obstacle_distance = Some(d);
            s.min_obstacle_agent = ids[i];
            s.min_obstacle = k;
            s.min_obstacle_time = t;
        }
        let violated = self.radius.filter(|&r| d < r);
        if violated.is_some() {
            s.obstacle_violation_ticks += 1;
        }
        self.breaches[1] = match violated {
            Some(radius) if !self.obstacle_violated => Some(Breach::Obstacle {
                agent: ids[i],
                obstacle: k,
                kind: self.obstacles[k].kind(),
                distance: d,
                radius,
            }),
            _ => None,
        };
        self.obstacle_violated = violated.is_some();
    }

    /// What the robots' filters did this tick.
    pub fn count_commands(&mut self, commands: &[Command]) {
        let s = &mut self.summary;
        for c in commands {
            let d = &c.diagnostics;
            s.reach_relaxations += u64::from(d.reach_relaxed);
            s.brakes += u64::from(d.safety_braked);
            s.max_constraints = s.max_constraints.max(u32::from(d.safety_constraints));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_violation_is_named_with_its_ticks_the_pair_and_the_obstacle() {
        let ball = Obstacle::Ball {
            centre: Vec3::new(0.0, 1.0, 0.0),
            radius: 0.1,
        };
        let mut t = SafetyTracker::new(2, &[ball], 1.9, Some(0.2));
        let ids = [7, 9];
        // 0.3 m apart (within two radii, 0.4) and agent 9 0.05 m from the ball; they close on
        // each other at 1 m/s (sideways motion does not count), 7 on the ball at 1.5 m/s.
        let positions = [Vec3::new(0.0, 0.55, 0.0), Vec3::new(0.0, 0.85, 0.0)];
        let velocities = [Vec3::new(0.3, 1.5, 0.0), Vec3::new(0.0, 0.5, 0.0)];
        let state = (&positions[..], &velocities[..]);
        t.observe(1.5, &ids, state, &[(0, 1)]);
        assert!((t.summary.max_closing_speed - 1.0).abs() < 1e-12);
        assert!((t.summary.max_obstacle_closing_speed - 1.5).abs() < 1e-12);
        let why = t.summary.violation().expect("violated");
        assert!(
            why.contains("on 1 ticks, closest 0.3000 m (7 and 9 at t = 1.500 s)"),
            "{why}"
        );
        assert!(
            why.contains("closest 0.0500 m (agent 9, obstacles[0]"),
            "{why}"
        );
        assert!(
            t.nearest.iter().all(|d| (d - 0.3).abs() < 1e-12),
            "{:?}",
            t.nearest
        );
        // Without [safety] there is no radius, so nothing to violate.
        let mut free = SafetyTracker::new(2, &[ball], 1.9, None);
        free.observe(1.5, &ids, state, &[(0, 1)]);
        assert_eq!(free.summary.violation(), None);
        assert_eq!(free.summary.min_obstacle_agent, 9);
    }
}
