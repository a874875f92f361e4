//! The sensing graph of one instant, built once per step and read by everyone who needs it:
//! the world's sensing (each agent's neighbours) and the recorder (the edge list, the rigidity
//! monitor's input). Each pair is tested once, not once per end and again by the recorder.
//!
//! The grid is not searched every step. A search lists the candidate pairs within the range plus
//! a skin ([`SKIN`] of the range); while no agent has moved more than [`REBUILD_AFTER`] of the
//! skin since, every pair in range is among them (each end moved less than half the skin), so a
//! step only tests the candidates, in order. The edges are those of a search every step, bit for
//! bit: the same pairs pass the same test.

use super::{SensingGrid, SensingRange};
use crate::geometry::{Dimension, Vec3};

/// The skin around the range that candidate pairs are listed within, as a fraction of the range:
/// the candidates are 1.2 (plane) to 1.3 (space) times the edges, and a search lasts while no
/// agent has moved [`REBUILD_AFTER`] of it (8 cm at a 1.9 m range).
pub const SKIN: f64 = 0.1;
/// How far an agent may move, as a fraction of the skin, before the candidates are listed anew:
/// less than the half that the argument needs, so that rounding never decides.
pub const REBUILD_AFTER: f64 = 0.45;

/// The edges of `G(t)` and every agent's neighbours, in index order.
#[derive(Clone, Debug)]
pub struct SensingGraph {
    range: SensingRange,
    /// Over the range plus the skin.
    grid: SensingGrid,
    /// Pairs `(i, j)`, `i < j`, within the range plus the skin at `anchors`, in lexicographic
    /// order; `anchors` are the positions of the last search.
    candidates: Vec<(usize, usize)>,
    /// Whether each candidate was in range at the last step, and this step's answers while
    /// they are worked out: the edges and neighbour lists are rebuilt only when one changed.
    in_range: Vec<bool>,
    in_range_now: Vec<bool>,
    /// The candidates' squared distances this step.
    squared: Vec<f64>,
    anchors: Vec<Vec3>,
    /// The squared distance an agent may move from its anchor before the next search.
    drift_squared: f64,
    /// Searches of the grid so far.
    searches: u64,
    /// Times the edges were rebuilt: equal revisions, equal edges.
    revision: u64,
    /// `(i, j)`, `i < j`, in lexicographic order (that of the all-pairs loop).
    edges: Vec<(usize, usize)>,
    /// Agent `i`'s neighbours are `adjacent[offsets[i]..offsets[i + 1]]`, ascending.
    offsets: Vec<u32>,
    adjacent: Vec<u32>,
}

/// Neighbours per agent, on average, that the graph holds without allocating: twice what a
/// measurement carries. A swarm crowded past it grows the buffers once.
pub const RESERVED_MEAN_DEGREE: usize = 2 * crate::messages::MAX_NEIGHBOURS;

impl SensingGraph {
    /// An empty graph with room for `agents` at [`RESERVED_MEAN_DEGREE`].
    pub fn with_capacity(range: SensingRange, agents: usize, dimension: Dimension) -> SensingGraph {
        let ends = agents * RESERVED_MEAN_DEGREE;
        // The skin's share more pairs than edges, in space.
        let pairs = ends / 2 + ends / 6;
        let skin = SKIN * range.lambda();
        let drift = REBUILD_AFTER * skin;
        SensingGraph {
            range,
            grid: SensingGrid::for_dimension(SensingRange::new(range.lambda() + skin), dimension),
            candidates: Vec::with_capacity(pairs),
            in_range: Vec::with_capacity(pairs),
            in_range_now: Vec::with_capacity(pairs),
            squared: Vec::with_capacity(pairs),
            anchors: Vec::with_capacity(agents),
            drift_squared: drift * drift,
            searches: 0,
            revision: 0,
            edges: Vec::with_capacity(ends / 2),
            offsets: Vec::with_capacity(agents + 1),
            adjacent: Vec::with_capacity(ends),
        }
    }

    pub fn range(&self) -> SensingRange {
        self.range
    }

    /// Searches of the grid for candidates so far (one per rebuild at most).
    pub fn searches(&self) -> u64 {
        self.searches
    }

    /// The graph on `positions` (by agent index), anew.
    pub fn rebuild(&mut self, positions: &[Vec3]) {
        let searched = self.drifted(positions);
        if searched {
            self.grid.rebuild(positions);
            self.grid.edges_into(positions, &mut self.candidates);
            self.anchors.clear();
            self.anchors.extend_from_slice(positions);
            self.searches += 1;
        }
        self.squared.clear();
        self.squared.extend(self.candidates.iter().map(|&(i, j)| {
            let d = positions[j] - positions[i];
            d.x * d.x + d.y * d.y + d.z * d.z
        }));
        self.range
            .senses_squared(&self.squared, &mut self.in_range_now);
        // Pairs cross the range rarely: most steps keep every edge, and the lists stand.
        if !searched && self.in_range_now == self.in_range {
            return;
        }
        std::mem::swap(&mut self.in_range, &mut self.in_range_now);
        self.revision += 1;
        self.edges.clear();
        self.edges.extend(
            self.candidates
                .iter()
                .zip(&self.in_range)
                .filter_map(|(&pair, &sensed)| sensed.then_some(pair)),
        );
        self.rebuild_adjacency(positions.len());
    }

    /// Whether an agent moved too far from its anchor (or the swarm changed, or a position is
    /// not a number) for the candidates to hold every pair in range.
    fn drifted(&self, positions: &[Vec3]) -> bool {
        self.anchors.len() != positions.len()
            || positions.iter().zip(&self.anchors).any(|(p, a)| {
                let d = p - a;
                let moved = d.x * d.x + d.y * d.y + d.z * d.z;
                moved > self.drift_squared || moved.is_nan()
            })
    }

    /// Every agent's neighbours from the edges.
    fn rebuild_adjacency(&mut self, agents: usize) {
        // Scattering the sorted edges to both ends leaves every row sorted: row r first gets
        // its neighbours below r, in the order of their own rows, then its neighbours above r,
        // in the order of its own.
        self.offsets.clear();
        self.offsets.resize(agents + 1, 0);
        for &(i, j) in &self.edges {
            self.offsets[i + 1] += 1;
            self.offsets[j + 1] += 1;
        }
        for k in 1..self.offsets.len() {
            self.offsets[k] += self.offsets[k - 1];
        }
        self.adjacent.clear();
        self.adjacent.resize(2 * self.edges.len(), 0);
        // `offsets[i]` serves as row i's write cursor, then is put back.
        for &(i, j) in &self.edges {
            self.adjacent[self.offsets[i] as usize] = j as u32;
            self.offsets[i] += 1;
            self.adjacent[self.offsets[j] as usize] = i as u32;
            self.offsets[j] += 1;
        }
        for k in (1..self.offsets.len()).rev() {
            self.offsets[k] = self.offsets[k - 1];
        }
        if let Some(first) = self.offsets.first_mut() {
            *first = 0;
        }
    }

    /// Counts the rebuilds of the edges: while it stands, so do they (a copy of them made at
    /// one revision needs no update until the next).
    pub fn revision(&self) -> u64 {
        self.revision
    }

    /// The edges `(i, j)`, `i < j`, in lexicographic order.
    pub fn edges(&self) -> &[(usize, usize)] {
        &self.edges
    }

    /// Agent `i`'s neighbours, ascending.
    pub fn neighbours(&self, i: usize) -> &[u32] {
        &self.adjacent[self.offsets[i] as usize..self.offsets[i + 1] as usize]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        /// Agents wandering by steps of up to 5 % of the range, some pairs passing through the
        /// range itself: every step's edges are exactly the pairs in range, and the grid is
        /// searched only when an agent has drifted.
        #[test]
        fn the_candidates_hold_every_pair_in_range_as_the_swarm_moves(
            start in proptest::collection::vec((0.0..6.0f64, 0.0..6.0f64, 0.0..2.0f64), 2..40),
            steps in proptest::collection::vec(
                proptest::collection::vec((-1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64), 40),
                1..60,
            ),
            space in any::<bool>(),
        ) {
            let range = SensingRange::new(1.5);
            let dimension = if space { Dimension::Space } else { Dimension::Plane };
            let z = |c: f64| if space { c } else { 0.0 };
            let mut positions: Vec<Vec3> =
                start.iter().map(|&(x, y, c)| Vec3::new(x, y, z(c))).collect();
            let mut graph = SensingGraph::with_capacity(range, positions.len(), dimension);
            for step in &steps {
                graph.rebuild(&positions);
                let in_range = range.edges(&positions);
                prop_assert_eq!(graph.edges(), in_range.as_slice());
                for (p, &(dx, dy, dz)) in positions.iter_mut().zip(step) {
                    *p += 0.05 * range.lambda() * Vec3::new(dx, dy, z(dz));
                }
            }
            prop_assert!(graph.searches() <= steps.len() as u64);
        }
    }

    #[test]
    fn a_swarm_that_barely_moves_is_searched_once() {
        let range = SensingRange::new(1.0);
        let mut positions: Vec<Vec3> = (0..10)
            .map(|k| Vec3::new(0.7 * k as f64, 0.0, 0.0))
            .collect();
        let mut graph = SensingGraph::with_capacity(range, positions.len(), Dimension::Plane);
        for _ in 0..20 {
            graph.rebuild(&positions);
            positions.iter_mut().for_each(|p| p.y += 0.001);
        }
        assert_eq!(graph.searches(), 1);
        // One agent 4.5 cm away from where it was searched (0.45 of a 10 cm skin): searched
        // again.
        positions[3].x += 0.046;
        graph.rebuild(&positions);
        assert_eq!(graph.searches(), 2);
        positions[5].x = f64::NAN;
        graph.rebuild(&positions);
        assert_eq!(graph.searches(), 3);
        assert!(graph.edges().iter().all(|&(i, j)| i != 5 && j != 5));
    }

    #[test]
    fn every_row_lists_the_agents_in_range_in_index_order() {
        let range = SensingRange::new(1.0);
        // A row of agents 0.6 m apart, in scrambled index order: each senses its neighbours
        // at 0.6 m, none at 1.2 m.
        let order = [3usize, 0, 4, 1, 2];
        let mut positions = vec![Vec3::zeros(); 5];
        for (k, &i) in order.iter().enumerate() {
            positions[i] = Vec3::new(0.6 * k as f64, 0.0, 0.0);
        }
        let mut graph = SensingGraph::with_capacity(range, 5, Dimension::Plane);
        graph.rebuild(&positions);
        assert_eq!(graph.edges(), range.edges(&positions).as_slice());
        assert_eq!(graph.neighbours(3), &[0]);
        assert_eq!(graph.neighbours(0), &[3, 4]);
        assert_eq!(graph.neighbours(4), &[0, 1]);
        assert_eq!(graph.neighbours(2), &[1]);
        // Rebuilt smaller, nothing of the old graph is left.
        graph.rebuild(&positions[..1]);
        assert!(graph.edges().is_empty());
        assert!(graph.neighbours(0).is_empty());
    }
}
