//! How close the robots came: the smallest distance between two robots over the run, each
//! agent's nearest neighbour at every tick and, with `[safety]`, the ticks with a pair inside two
//! radii and what the robots' filters did (relaxations of the reach-CBF, braking).

use serde::{Deserialize, Serialize};
use swarm_model::messages::Command;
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
}

/// Tracks the figures of [`SafetySummary`] tick by tick.
#[derive(Clone, Debug)]
pub struct SafetyTracker {
    pub summary: SafetySummary,
    /// Each agent's distance to its nearest sensed neighbour this tick (infinite with none).
    pub nearest: Vec<f64>,
}

impl SafetyTracker {
    pub fn new(agents: usize, contact_distance: Option<f64>) -> SafetyTracker {
        SafetyTracker {
            summary: SafetySummary {
                contact_distance,
                ..SafetySummary::default()
            },
            nearest: vec![f64::INFINITY; agents],
        }
    }

    /// One tick's positions and sensed edges (every pair closer than the range is an edge).
    pub fn observe(&mut self, t: f64, ids: &[u32], positions: &[Vec3], edges: &[(usize, usize)]) {
        self.nearest.fill(f64::INFINITY);
        let mut closest = f64::INFINITY;
        let mut pair = (0, 0);
        for &(i, j) in edges {
            let d = (positions[i] - positions[j]).norm();
            self.nearest[i] = self.nearest[i].min(d);
            self.nearest[j] = self.nearest[j].min(d);
            if d < closest {
                closest = d;
                pair = (i, j);
            }
        }
        let s = &mut self.summary;
        if closest.is_finite() && s.min_distance.is_none_or(|m| closest < m) {
            s.min_distance = Some(closest);
            s.min_distance_pair = [ids[pair.0], ids[pair.1]];
            s.min_distance_time = t;
        }
        if s.contact_distance.is_some_and(|c| closest < c) {
            s.violation_ticks += 1;
        }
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
