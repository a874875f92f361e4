//! The sensing graph `G(t)` of the paper: `(i, j)` is an edge iff `||p_j - p_i|| <= lambda`, the
//! same range for every agent. Written once here; the world's sensing, the recorder, the metrics,
//! the validation, the reference assignment and the plots all ask this type.
//!
//! Finding the pairs goes through a [`SensingGrid`] of square cells of side `lambda`: two agents
//! in range lie in the same or adjacent cells, so each query looks at 9 cells (3 runs of
//! consecutive cells in the grid's order) and a swarm of N spread agents costs O(N) rather than
//! O(N^2). Edge lists come out in the all-pairs loop's order, so every sum over them rounds the
//! same way.

use crate::geometry::Vec2;

/// A grid cell: `floor(p / lambda)` per axis (saturating; a NaN coordinate lands in cell 0 and
/// is never in range of anything).
type Cell = (i64, i64);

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

    /// The edges `(i, j)`, `i < j`, of the sensing graph on `positions`, in lexicographic order
    /// (a grid built for the call; a caller that asks every tick keeps a [`SensingGrid`]).
    pub fn edges(&self, positions: &[Vec2]) -> Vec<(usize, usize)> {
        let mut grid = SensingGrid::new(*self);
        grid.rebuild(positions);
        let mut edges = Vec::new();
        grid.edges_into(positions, &mut edges);
        edges
    }

    fn cell(&self, p: Vec2) -> Cell {
        // `as` saturates, and maps NaN to 0.
        (
            (p.x / self.lambda).floor() as i64,
            (p.y / self.lambda).floor() as i64,
        )
    }
}

/// The agents bucketed by cell, rebuilt from their positions (allocation-free once its buffers
/// have grown to the swarm).
#[derive(Clone, Debug)]
pub struct SensingGrid {
    range: SensingRange,
    /// `(cell, agent)`, sorted: the agents of a cell are contiguous and ascending.
    entries: Vec<(Cell, u32)>,
    /// `(cell, start, end)` into `entries`, sorted by cell.
    cells: Vec<(Cell, u32, u32)>,
    /// One agent's neighbours while the edge list is built.
    scratch: Vec<u32>,
}

impl SensingGrid {
    pub fn new(range: SensingRange) -> SensingGrid {
        SensingGrid {
            range,
            entries: Vec::new(),
            cells: Vec::new(),
            scratch: Vec::new(),
        }
    }

    pub fn range(&self) -> SensingRange {
        self.range
    }

    /// Buckets `positions` (by agent index) anew.
    pub fn rebuild(&mut self, positions: &[Vec2]) {
        self.entries.clear();
        self.entries.extend(
            positions
                .iter()
                .enumerate()
                .map(|(i, &p)| (self.range.cell(p), i as u32)),
        );
        self.entries.sort_unstable();
        self.cells.clear();
        let mut start = 0;
        for k in 1..=self.entries.len() {
            if k == self.entries.len() || self.entries[k].0 != self.entries[start].0 {
                self.cells
                    .push((self.entries[start].0, start as u32, k as u32));
                start = k;
            }
        }
    }

    /// Calls `f(j)` for every agent `j != i` that agent `i` senses, in the grid's order (by
    /// cell, then index): the 3 rows of 3 cells around `i` are each a run of consecutive
    /// buckets, found with one binary search each.
    pub fn for_each_neighbour(&self, positions: &[Vec2], i: usize, mut f: impl FnMut(usize)) {
        let p = positions[i];
        let (cx, cy) = self.range.cell(p);
        for dx in -1..=1i64 {
            let x = cx.saturating_add(dx);
            let first = (x, cy.saturating_sub(1));
            let last = (x, cy.saturating_add(1));
            let from = self.cells.partition_point(|c| c.0 < first);
            let to = self.cells.partition_point(|c| c.0 <= last);
            if from >= to {
                continue;
            }
            let (start, end) = (self.cells[from].1, self.cells[to - 1].2);
            for &(_, j) in &self.entries[start as usize..end as usize] {
                let j = j as usize;
                if j != i && self.range.senses(p, positions[j]) {
                    f(j);
                }
            }
        }
    }

    /// The edges `(i, j)`, `i < j`, in lexicographic order (that of the all-pairs loop),
    /// written into `edges` (cleared first); `positions` must be those of the last
    /// [`SensingGrid::rebuild`]. Each agent's few neighbours are sorted, not the whole list.
    pub fn edges_into(&mut self, positions: &[Vec2], edges: &mut Vec<(usize, usize)>) {
        edges.clear();
        let mut mine = std::mem::take(&mut self.scratch);
        for i in 0..positions.len() {
            mine.clear();
            self.for_each_neighbour(positions, i, |j| {
                if j > i {
                    mine.push(j as u32);
                }
            });
            mine.sort_unstable();
            edges.extend(mine.iter().map(|&j| (i, j as usize)));
        }
        self.scratch = mine;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// The agents (indices, ascending) that agent `i` senses, through a grid.
    fn neighbours(range: SensingRange, positions: &[Vec2], i: usize) -> Vec<usize> {
        let mut grid = SensingGrid::new(range);
        grid.rebuild(positions);
        let mut out = Vec::new();
        grid.for_each_neighbour(positions, i, |j| out.push(j));
        out.sort_unstable();
        out
    }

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
        assert_eq!(neighbours(range, &pos, 0), vec![1, 2]);
        assert_eq!(neighbours(range, &pos, 1), vec![0]);
        let mut grid = SensingGrid::new(range);
        grid.rebuild(&pos[..2]);
        let mut reused = vec![(7, 7)];
        grid.edges_into(&pos[..2], &mut reused);
        assert_eq!(reused, vec![(0, 1)]);
    }

    /// The definition: every pair tested.
    fn all_pairs(range: SensingRange, positions: &[Vec2]) -> Vec<(usize, usize)> {
        let mut edges = Vec::new();
        for i in 0..positions.len() {
            for j in i + 1..positions.len() {
                if range.senses(positions[i], positions[j]) {
                    edges.push((i, j));
                }
            }
        }
        edges
    }

    /// Positions on a lattice of step `lambda / 4` (so that many sit exactly on cell borders
    /// and many pairs exactly at range), jittered or not, with a few far away.
    fn swarm() -> impl Strategy<Value = (f64, Vec<Vec2>)> {
        (
            prop::sample::select(vec![0.5, 1.0, 1.9, 2.0]),
            prop::collection::vec(
                (-40i32..40, -40i32..40, prop::bool::ANY, -1e-9f64..1e-9),
                0..120,
            ),
        )
            .prop_map(|(lambda, pts)| {
                let q = lambda / 4.0;
                let pos = pts
                    .into_iter()
                    .map(|(x, y, jitter, e)| {
                        let p = Vec2::new(f64::from(x) * q, f64::from(y) * q);
                        if jitter {
                            p + Vec2::new(e, -e)
                        } else {
                            p
                        }
                    })
                    .collect();
                (lambda, pos)
            })
    }

    proptest! {
        #[test]
        fn the_grid_finds_exactly_the_pairs_in_range_in_the_same_order((lambda, pos) in swarm()) {
            let range = SensingRange::new(lambda);
            let mut grid = SensingGrid::new(range);
            grid.rebuild(&pos);
            let mut edges = Vec::new();
            grid.edges_into(&pos, &mut edges);
            prop_assert_eq!(&edges, &all_pairs(range, &pos));
            for i in 0..pos.len() {
                let mut seen = Vec::new();
                grid.for_each_neighbour(&pos, i, |j| seen.push(j));
                seen.sort_unstable();
                let expected: Vec<usize> = (0..pos.len())
                    .filter(|&j| j != i && range.senses(pos[i], pos[j]))
                    .collect();
                prop_assert_eq!(seen, expected);
            }
        }
    }

    #[test]
    fn pairs_exactly_at_range_across_cell_borders_and_odd_coordinates() {
        let range = SensingRange::new(1.0);
        let pos = [
            Vec2::new(0.0, 0.0),
            Vec2::new(1.0, 0.0),  // exactly at range, next cell
            Vec2::new(-1.0, 0.0), // exactly at range, cell -1
            Vec2::new(0.6, 0.8),  // exactly at range diagonally
            Vec2::new(2.0, 0.0),  // two cells away, in range of agent 1
            Vec2::new(f64::NAN, 0.0),
            Vec2::new(f64::INFINITY, 0.0),
            Vec2::new(-0.0, -1e-300),
        ];
        assert_eq!(range.edges(&pos), all_pairs(range, &pos));
        assert!(range.edges(&pos).contains(&(0, 1)) && range.edges(&pos).contains(&(1, 4)));
        assert_eq!(
            neighbours(range, &pos, 5),
            Vec::<usize>::new(),
            "NaN senses nothing"
        );
    }
}
