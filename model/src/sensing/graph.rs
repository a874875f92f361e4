//! The sensing graph of one instant, built once per step and read by everyone who needs it:
//! the world's sensing (each agent's neighbours) and the recorder (the edge list, the rigidity
//! monitor's input). Each pair is tested once, not once per end and again by the recorder.

use super::{SensingGrid, SensingRange};
use crate::geometry::{Dimension, Vec3};

/// The edges of `G(t)` and every agent's neighbours, in index order.
#[derive(Clone, Debug)]
pub struct SensingGraph {
    grid: SensingGrid,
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
        SensingGraph {
            grid: SensingGrid::for_dimension(range, dimension),
            edges: Vec::with_capacity(ends / 2),
            offsets: Vec::with_capacity(agents + 1),
            adjacent: Vec::with_capacity(ends),
        }
    }

    pub fn range(&self) -> SensingRange {
        self.grid.range()
    }

    /// The graph on `positions` (by agent index), anew.
    pub fn rebuild(&mut self, positions: &[Vec3]) {
        self.grid.rebuild(positions);
        self.grid.edges_into(positions, &mut self.edges);
        // Scattering the sorted edges to both ends leaves every row sorted: row r first gets
        // its neighbours below r, in the order of their own rows, then its neighbours above r,
        // in the order of its own.
        self.offsets.clear();
        self.offsets.resize(positions.len() + 1, 0);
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
