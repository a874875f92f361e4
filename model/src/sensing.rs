//! The sensing graph `G(t)` of the paper: `(i, j)` is an edge iff `||p_j - p_i|| <= lambda`, the
//! same range for every agent. Written once here; the world's sensing, the recorder, the metrics,
//! the validation, the reference assignment and the plots all ask this type.

use crate::geometry::Vec2;

/// The sensing range `lambda` and the edge rule built on it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SensingRange {
    lambda: f64,
}

impl SensingRange {
    pub fn new(lambda: f64) -> SensingRange {
        SensingRange { lambda }
    }

    /// `lambda` (m).
    pub fn lambda(&self) -> f64 {
        self.lambda
    }

    /// Whether a neighbour at `distance` (m) is sensed. A link exactly at the range is up.
    pub fn reaches(&self, distance: f64) -> bool {
        distance <= self.lambda
    }

    /// Whether an agent at `from` senses one at `to`.
    pub fn senses(&self, from: Vec2, to: Vec2) -> bool {
        self.reaches((to - from).norm())
    }

    /// The edges `(i, j)`, `i < j`, of the sensing graph on `positions`, in lexicographic order,
    /// written into `edges` (cleared first) so that a caller can reuse its buffer every tick.
    pub fn edges_into(&self, positions: &[Vec2], edges: &mut Vec<(usize, usize)>) {
        edges.clear();
        for i in 0..positions.len() {
            for j in i + 1..positions.len() {
                if self.senses(positions[i], positions[j]) {
                    edges.push((i, j));
                }
            }
        }
    }

    /// [`SensingRange::edges_into`] into a new list.
    pub fn edges(&self, positions: &[Vec2]) -> Vec<(usize, usize)> {
        let mut edges = Vec::new();
        self.edges_into(positions, &mut edges);
        edges
    }

    /// The agents (indices, in order) that agent `i` senses, itself excluded.
    pub fn neighbours<'a>(
        &'a self,
        positions: &'a [Vec2],
        i: usize,
    ) -> impl Iterator<Item = usize> + 'a {
        (0..positions.len()).filter(move |&j| j != i && self.senses(positions[i], positions[j]))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_link_exactly_at_the_range_is_sensed_and_the_rule_is_symmetric() {
        let range = SensingRange::new(2.0);
        let pos = [
            Vec2::new(0.0, 0.0),
            Vec2::new(1.0, 0.0),
            Vec2::new(0.0, 2.0),
        ];
        assert_eq!(range.edges(&pos), vec![(0, 1), (0, 2)]);
        assert!(range.senses(pos[0], pos[2]) && range.senses(pos[2], pos[0]));
        assert!(!range.senses(pos[1], pos[2]), "sqrt(5) > 2");
        assert_eq!(range.neighbours(&pos, 0).collect::<Vec<_>>(), vec![1, 2]);
        assert_eq!(range.neighbours(&pos, 1).collect::<Vec<_>>(), vec![0]);
        let mut reused = vec![(7, 7)];
        range.edges_into(&pos[..2], &mut reused);
        assert_eq!(reused, vec![(0, 1)]);
    }
}
