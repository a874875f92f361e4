//! A topological certificate of rigidity, O(edges): the sensed graph contains a Henneberg
//! construction of the followers on the leaders. Ranking the agents in the reference
//! assignment's order (leaders first, then by level, then by index), a follower with two sensed
//! neighbours ranked before it is located by their two bearings once they are (unless the two
//! bearings are parallel); by induction from the leaders, every follower is, and `B_ff` is
//! non-singular. The reference links alone make such a construction (references have lower
//! levels), so this holds whenever they are all up, and often when some are down.
//!
//! It says nothing of the margin: the two bearings may be close to parallel. The rigidity
//! monitor still measures `lambda_min` at every record row; this only decides whether a change
//! of topology between rows needs the monitor at once.

/// Each agent's rank in the construction order, and the count per agent of sensed neighbours
/// ranked before it (reused between calls).
#[derive(Clone, Debug)]
pub struct ConstructionOrder {
    rank: Vec<u32>,
    is_follower: Vec<bool>,
    earlier: Vec<u32>,
}

impl ConstructionOrder {
    /// From each agent's level: `None` for a leader, `Some(level)` (at least 1) for a follower.
    pub fn new(levels: &[Option<u32>]) -> ConstructionOrder {
        let mut order: Vec<usize> = (0..levels.len()).collect();
        order.sort_by_key(|&i| (levels[i].unwrap_or(0), i));
        let mut rank = vec![0; levels.len()];
        for (r, &i) in order.iter().enumerate() {
            rank[i] = r as u32;
        }
        ConstructionOrder {
            rank,
            is_follower: levels.iter().map(Option::is_some).collect(),
            earlier: vec![0; levels.len()],
        }
    }

    /// Whether every follower senses at least two agents ranked before it in `edges`.
    pub fn certifies(&mut self, edges: &[(usize, usize)]) -> bool {
        self.earlier.fill(0);
        for &(i, j) in edges {
            let later = if self.rank[i] < self.rank[j] { j } else { i };
            self.earlier[later] += 1;
        }
        self.earlier
            .iter()
            .zip(&self.is_follower)
            .all(|(&n, &follower)| !follower || n >= 2)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{Dimension, Vec3};
    use crate::rigidity::RigidityMonitor;

    #[test]
    fn a_follower_left_with_one_earlier_neighbour_is_not_certified() {
        // Leaders 0 and 1; follower 2 (level 1) on both; follower 3 (level 2) on 1 and 2.
        let mut order = ConstructionOrder::new(&[None, None, Some(1), Some(2)]);
        let full = [(0, 1), (0, 2), (1, 2), (1, 3), (2, 3)];
        assert!(order.certifies(&full));
        // 3's link to 1 lost: it keeps one earlier neighbour.
        assert!(!order.certifies(&[(0, 1), (0, 2), (1, 2), (2, 3)]));
        // 2's link to 0 lost, but 2 then has only leader 1 before it; 3 still has 1 and 2.
        assert!(!order.certifies(&[(0, 1), (1, 2), (1, 3), (2, 3)]));
        // An extra link 0-3 makes up for 3's lost link to 1.
        assert!(order.certifies(&[(0, 1), (0, 2), (0, 3), (1, 2), (2, 3)]));
    }

    #[test]
    fn what_it_certifies_the_monitor_finds_rigid() {
        // A triangle strip: every follower at a generic angle to its two predecessors.
        let mut positions = vec![Vec3::new(0.0, 0.0, 0.0), Vec3::new(1.0, 0.1, 0.0)];
        for k in 2..40 {
            let (a, b) = (positions[k - 2], positions[k - 1]);
            let mid = (a + b) * 0.5;
            let normal =
                Vec3::new(-(b - a).y, (b - a).x, 0.0) * if k % 2 == 0 { 0.9 } else { -0.8 };
            positions.push(mid + normal + Vec3::new(0.3, 0.0, 0.0));
        }
        let levels: Vec<Option<u32>> = (0..40).map(|k| (k >= 2).then_some(k as u32)).collect();
        let followers: Vec<usize> = (2..40).collect();
        let mut order = ConstructionOrder::new(&levels);
        let mut monitor = RigidityMonitor::new(40, &followers, Dimension::Plane);
        let mut edges: Vec<(usize, usize)> = vec![(0, 1)];
        for k in 2..40 {
            edges.push((k - 2, k));
            edges.push((k - 1, k));
        }
        assert!(order.certifies(&edges));
        assert!(!monitor.evaluate(&positions, &edges).lost);
        // Drop every link of follower 20 but one: neither certified nor rigid.
        let cut: Vec<(usize, usize)> = edges.iter().copied().filter(|&e| e != (18, 20)).collect();
        assert!(!order.certifies(&cut));
        assert!(monitor.evaluate(&positions, &cut).lost);
    }
}
