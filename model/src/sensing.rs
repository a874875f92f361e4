//! The sensing graph `G(t)` of the paper: `(i, j)` is an edge iff `||p_j - p_i|| <= lambda`, the
//! same range for every agent. Written once here; the world's sensing, the recorder, the metrics,
//! the validation, the reference assignment and the plots all ask this type.
//!
//! Finding the pairs goes through a [`SensingGrid`] of square (in space, cubic) cells of side
//! `lambda`: two agents in range lie in the same or adjacent cells, so each query looks at 9
//! cells in the plane (3 runs of consecutive cells in the grid's order) or 27 in space (9 runs),
//! and a swarm of N spread agents costs O(N) rather than O(N^2). Edge lists come out in the
//! all-pairs loop's order, so every sum over them rounds the same way.

use crate::geometry::{Dimension, Vec3};

mod graph;
pub use graph::{SensingGraph, RESERVED_MEAN_DEGREE};

/// A grid cell: `floor(p / lambda)` per axis, `z` in space only (saturating; a NaN coordinate
/// lands in cell 0 and is never in range of anything).
type Cell = (i64, i64, i64);

/// The sensing range `lambda` and the edge rule built on it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SensingRange {
    lambda: f64,
    /// Squared distances below `inside` are certainly in range and above `outside` certainly
    /// not, whatever the rounding of the norm: only the thin band between needs the square root.
    inside: f64,
    outside: f64,
}

impl SensingRange {
    pub fn new(lambda: f64) -> SensingRange {
        // The band is 1e-9 wide, relative: the squared distance and lambda^2 carry a few
        // ulps (1e-16) of rounding each, far inside it.
        SensingRange {
            lambda,
            inside: lambda * lambda * (1.0 - 1e-9),
            outside: lambda * lambda * (1.0 + 1e-9),
        }
    }

    /// `lambda` (m).
    pub fn lambda(&self) -> f64 {
        self.lambda
    }

    /// Whether a neighbour at `distance` (m) is sensed. A link exactly at the range is up.
    pub fn reaches(&self, distance: f64) -> bool {
        distance <= self.lambda
    }

    /// Whether an agent at `from` senses one at `to`: `reaches(|to - from|)`, decided without
    /// the square root away from the range itself.
    pub fn senses(&self, from: Vec3, to: Vec3) -> bool {
        let d = to - from;
        self.senses_at(d.x * d.x + d.y * d.y + d.z * d.z)
    }

    /// The rule on a squared distance: only the thin band around the range needs the square
    /// root (also NaN, which is in no band and below nothing: not sensed).
    fn senses_at(&self, squared: f64) -> bool {
        if self.in_band(squared) {
            self.reaches(squared.sqrt())
        } else {
            squared < self.inside
        }
    }

    fn in_band(&self, squared: f64) -> bool {
        (squared >= self.inside) & (squared <= self.outside)
    }

    /// [`SensingRange::senses`] for many pairs at once, from their squared distances: the same
    /// answers (NaN included), without a branch per pair. Whether a pair is in range is a coin
    /// toss for a third of a swarm's candidate pairs, so a branch on it is mispredicted that
    /// often; here the answer is a comparison written as a value, and only the pairs in the thin
    /// band around the range (almost never one) are decided again by the square root.
    pub fn senses_squared(&self, squared: &[f64], sensed: &mut Vec<bool>) {
        sensed.clear();
        sensed.extend(squared.iter().map(|&s| s < self.inside));
        if squared.iter().fold(false, |any, &s| any | self.in_band(s)) {
            for (answer, &s) in sensed.iter_mut().zip(squared) {
                *answer = self.senses_at(s);
            }
        }
    }

    /// The edges `(i, j)`, `i < j`, of the sensing graph on `positions`, in lexicographic order
    /// (a grid built for the call; a caller that asks every tick keeps a [`SensingGrid`]).
    pub fn edges(&self, positions: &[Vec3]) -> Vec<(usize, usize)> {
        // Cubic cells: right for any positions.
        let mut grid = SensingGrid::for_dimension(*self, Dimension::Space);
        grid.rebuild(positions);
        let mut edges = Vec::new();
        grid.edges_into(positions, &mut edges);
        edges
    }

    fn cell(&self, p: Vec3, dimension: Dimension) -> Cell {
        // `as` saturates, and maps NaN to 0.
        let at = |x: f64| (x / self.lambda).floor() as i64;
        match dimension {
            Dimension::Plane => (at(p.x), at(p.y), 0),
            Dimension::Space => (at(p.x), at(p.y), at(p.z)),
        }
    }
}

/// The agents bucketed by cell, rebuilt from their positions (allocation-free once its buffers
/// have grown to the swarm: every buffer holds at most one entry per agent).
#[derive(Clone, Debug)]
pub struct SensingGrid {
    range: SensingRange,
    /// Whether cells are split along `z` too. A planar grid ignores `z`, which is exact for
    /// positions in one plane `z = const` and merely slower (more candidates) otherwise.
    dimension: Dimension,
    /// `(cell, agent)`, sorted: the agents of a cell are contiguous and ascending.
    entries: Vec<(Cell, u32)>,
    /// The agents and their positions in `entries`' order, so that a query reads memory in
    /// sequence.
    agents: Vec<u32>,
    positions: Vec<Vec3>,
    /// Each occupied cell's neighbourhood, [`SensingGrid::runs`] runs of `entries` per cell:
    /// in the plane the rows `x - 1, x, x + 1`, each the run of cells `y - 1 ..= y + 1`; in space
    /// the nine columns `(x + dx, y + dy)`, each the run of cells `z - 1 ..= z + 1`.
    neighbourhoods: Vec<(u32, u32)>,
    /// The occupied cell (index into `neighbourhoods`) of each agent.
    cell_of: Vec<u32>,
    /// While the edge list is built: the pairs found, the start of each agent's bucket and
    /// the write cursor in it, and the buckets.
    pairs: Vec<(u32, u32)>,
    starts: Vec<u32>,
    cursor: Vec<u32>,
    scratch: Vec<u32>,
}

impl SensingGrid {
    /// A planar grid: cells in `x` and `y`.
    pub fn new(range: SensingRange) -> SensingGrid {
        SensingGrid {
            range,
            dimension: Dimension::Plane,
            entries: Vec::new(),
            agents: Vec::new(),
            positions: Vec::new(),
            neighbourhoods: Vec::new(),
            cell_of: Vec::new(),
            pairs: Vec::new(),
            starts: Vec::new(),
            cursor: Vec::new(),
            scratch: Vec::new(),
        }
    }

    /// The grid for a swarm in `dimension` (cubic cells in space).
    pub fn for_dimension(range: SensingRange, dimension: Dimension) -> SensingGrid {
        SensingGrid {
            dimension,
            ..SensingGrid::new(range)
        }
    }

    pub fn range(&self) -> SensingRange {
        self.range
    }

    /// Runs of consecutive cells in one cell's neighbourhood.
    fn runs(&self) -> usize {
        match self.dimension {
            Dimension::Plane => 3,
            Dimension::Space => 9,
        }
    }

    /// The first and last cell of run `k` of `cell`'s neighbourhood, `None` past the saturated
    /// edge of the grid (coordinates near 1e19 lambda), where there is no row beyond.
    fn run(&self, cell: Cell, k: usize) -> Option<(Cell, Cell)> {
        let (x, y, z) = cell;
        match self.dimension {
            Dimension::Plane => {
                let row = x.checked_add(k as i64 - 1)?;
                Some(((row, y.saturating_sub(1), z), (row, y.saturating_add(1), z)))
            }
            Dimension::Space => {
                let row = x.checked_add(k as i64 / 3 - 1)?;
                let column = y.checked_add(k as i64 % 3 - 1)?;
                Some((
                    (row, column, z.saturating_sub(1)),
                    (row, column, z.saturating_add(1)),
                ))
            }
        }
    }

    /// Buckets `positions` (by agent index) anew.
    pub fn rebuild(&mut self, positions: &[Vec3]) {
        self.entries.clear();
        let (range, dimension) = (self.range, self.dimension);
        self.entries.extend(
            positions
                .iter()
                .enumerate()
                .map(|(i, &p)| (range.cell(p, dimension), i as u32)),
        );
        self.entries.sort_unstable();
        self.agents.clear();
        self.agents.extend(self.entries.iter().map(|e| e.1));
        self.positions.clear();
        self.positions
            .extend(self.agents.iter().map(|&i| positions[i as usize]));
        self.cell_of.clear();
        self.cell_of.resize(positions.len(), 0);
        self.neighbourhoods.clear();
        // Cells come in ascending order, and so do the bounds of their neighbouring runs
        // (`(x + dx, y - 1)` and `(x + dx, y + 1)` grow with `(x, y)`, and so in space): each
        // bound is a cursor that only moves forward, O(N) for the whole grid.
        let runs = self.runs();
        let mut firsts = [0usize; 9];
        let mut ends = [0usize; 9];
        let mut start = 0;
        while start < self.entries.len() {
            let cell = self.entries[start].0;
            let mut end = start;
            while end < self.entries.len() && self.entries[end].0 == cell {
                end += 1;
            }
            let occupied = (self.neighbourhoods.len() / runs) as u32;
            for k in 0..runs {
                // Beyond the saturated edge: an empty run rather than this one visited twice.
                let Some((first, last)) = self.run(cell, k) else {
                    self.neighbourhoods.push((0, 0));
                    continue;
                };
                let entries = &self.entries;
                while firsts[k] < entries.len() && entries[firsts[k]].0 < first {
                    firsts[k] += 1;
                }
                ends[k] = ends[k].max(firsts[k]);
                while ends[k] < entries.len() && entries[ends[k]].0 <= last {
                    ends[k] += 1;
                }
                self.neighbourhoods.push((firsts[k] as u32, ends[k] as u32));
            }
            for e in &self.entries[start..end] {
                self.cell_of[e.1 as usize] = occupied;
            }
            start = end;
        }
    }

    /// The runs of the neighbourhood of agent `i`'s cell.
    fn neighbourhood(&self, i: usize) -> &[(u32, u32)] {
        let runs = self.runs();
        let at = self.cell_of[i] as usize * runs;
        &self.neighbourhoods[at..at + runs]
    }

    /// Calls `f(j)` for every agent `j != i` that agent `i` senses, in the grid's order (by
    /// cell, then index); `positions` must be those of the last [`SensingGrid::rebuild`].
    pub fn for_each_neighbour(&self, positions: &[Vec3], i: usize, mut f: impl FnMut(usize)) {
        let p = positions[i];
        for &(from, to) in self.neighbourhood(i) {
            let (from, to) = (from as usize, to as usize);
            for (&j, &q) in self.agents[from..to].iter().zip(&self.positions[from..to]) {
                let j = j as usize;
                if j != i && self.range.senses(p, q) {
                    f(j);
                }
            }
        }
    }

    /// The edges `(i, j)`, `i < j`, in lexicographic order (that of the all-pairs loop),
    /// written into `edges` (cleared first); `positions` must be those of the last
    /// [`SensingGrid::rebuild`].
    ///
    /// Each pair is tested once: an agent looks only forward in the grid's order, at the rest
    /// of its own run (its own cell and the next, contiguous in `entries`) and at the runs after
    /// it in its neighbourhood; the pairs found are then bucketed by their lower index (a
    /// counting sort) and each agent's few higher neighbours sorted.
    pub fn edges_into(&mut self, positions: &[Vec3], edges: &mut Vec<(usize, usize)>) {
        debug_assert_eq!(positions.len(), self.agents.len());
        let range = self.range;
        let per_cell = self.runs();
        let middle = per_cell / 2;
        let (agents, sorted) = (&self.agents, &self.positions);
        self.pairs.clear();
        for (k, (&i, &p)) in agents.iter().zip(sorted).enumerate() {
            let at = self.cell_of[i as usize] as usize * per_cell;
            let runs = &self.neighbourhoods[at..at + per_cell];
            let own = (k + 1, runs[middle].1 as usize);
            let later = runs[middle + 1..]
                .iter()
                .map(|&(from, to)| (from as usize, to as usize));
            for (from, to) in std::iter::once(own).chain(later) {
                for (&j, &q) in agents[from..to].iter().zip(&sorted[from..to]) {
                    if range.senses(p, q) {
                        self.pairs.push((i.min(j), i.max(j)));
                    }
                }
            }
        }
        // Bucket by the lower index; `starts[i]` ends as where agent i's bucket begins.
        self.starts.clear();
        self.starts.resize(positions.len() + 1, 0);
        for &(i, _) in &self.pairs {
            self.starts[i as usize + 1] += 1;
        }
        for k in 1..self.starts.len() {
            self.starts[k] += self.starts[k - 1];
        }
        self.scratch.clear();
        self.scratch.resize(self.pairs.len(), 0);
        let mut cursor = std::mem::take(&mut self.cursor);
        cursor.clear();
        cursor.extend_from_slice(&self.starts[..positions.len()]);
        for &(i, j) in &self.pairs {
            self.scratch[cursor[i as usize] as usize] = j;
            cursor[i as usize] += 1;
        }
        self.cursor = cursor;
        edges.clear();
        for i in 0..positions.len() {
            let bucket = &mut self.scratch[self.starts[i] as usize..self.starts[i + 1] as usize];
            bucket.sort_unstable();
            edges.extend(bucket.iter().map(|&j| (i, j as usize)));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn p2(x: f64, y: f64) -> Vec3 {
        Vec3::new(x, y, 0.0)
    }

    /// The agents (indices, ascending) that agent `i` senses, through a grid.
    fn neighbours(range: SensingRange, positions: &[Vec3], i: usize) -> Vec<usize> {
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
        let pos = [p2(0.0, 0.0), p2(1.0, 0.0), p2(0.0, 2.0)];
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

    /// The agents `grid` finds in range of agent `i`, ascending.
    fn grid_neighbours(grid: &SensingGrid, positions: &[Vec3], i: usize) -> Vec<usize> {
        let mut seen = Vec::new();
        grid.for_each_neighbour(positions, i, |j| seen.push(j));
        seen.sort_unstable();
        seen
    }

    /// The definition: every other agent within range of agent `i`, ascending.
    fn in_range_of(range: SensingRange, positions: &[Vec3], i: usize) -> Vec<usize> {
        (0..positions.len())
            .filter(|&j| j != i && range.reaches((positions[j] - positions[i]).norm()))
            .collect()
    }

    /// The definition: every pair tested.
    fn all_pairs(range: SensingRange, positions: &[Vec3]) -> Vec<(usize, usize)> {
        let mut edges = Vec::new();
        for i in 0..positions.len() {
            for j in i + 1..positions.len() {
                if range.reaches((positions[j] - positions[i]).norm()) {
                    edges.push((i, j));
                }
            }
        }
        edges
    }

    /// Positions on a lattice of step `lambda / 4` (so that many sit exactly on cell borders
    /// and many pairs exactly at range), jittered or not, with a few far away.
    fn swarm() -> impl Strategy<Value = (f64, Vec<Vec3>)> {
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
                        let p = p2(f64::from(x) * q, f64::from(y) * q);
                        if jitter {
                            p + p2(e, -e)
                        } else {
                            p
                        }
                    })
                    .collect();
                (lambda, pos)
            })
    }

    proptest! {
        /// Cubic cells find exactly the pairs in range in space, on a lattice whose points
        /// sit on cell borders in all three axes.
        #[test]
        fn in_space_the_grid_finds_exactly_the_pairs_in_range(
            lambda in prop::sample::select(vec![0.5, 1.0, 1.9]),
            pts in prop::collection::vec((-12i32..12, -12i32..12, -12i32..12), 0..150),
        ) {
            let q = lambda / 4.0;
            let pos: Vec<Vec3> = pts
                .into_iter()
                .map(|(x, y, z)| Vec3::new(f64::from(x), f64::from(y), f64::from(z)) * q)
                .collect();
            let range = SensingRange::new(lambda);
            let mut grid = SensingGrid::for_dimension(range, Dimension::Space);
            grid.rebuild(&pos);
            let mut edges = Vec::new();
            grid.edges_into(&pos, &mut edges);
            prop_assert_eq!(&edges, &all_pairs(range, &pos));
            for i in 0..pos.len() {
                prop_assert_eq!(grid_neighbours(&grid, &pos, i), in_range_of(range, &pos, i));
            }
        }

        #[test]
        fn the_grid_finds_exactly_the_pairs_in_range_in_the_same_order((lambda, pos) in swarm()) {
            let range = SensingRange::new(lambda);
            let mut grid = SensingGrid::new(range);
            grid.rebuild(&pos);
            let mut edges = Vec::new();
            grid.edges_into(&pos, &mut edges);
            prop_assert_eq!(&edges, &all_pairs(range, &pos));
            let mut graph = SensingGraph::with_capacity(range, 0, Dimension::Plane);
            graph.rebuild(&pos);
            for i in 0..pos.len() {
                let expected = in_range_of(range, &pos, i);
                prop_assert_eq!(&grid_neighbours(&grid, &pos, i), &expected);
                let rows: Vec<usize> = graph.neighbours(i).iter().map(|&j| j as usize).collect();
                prop_assert_eq!(rows, expected);
            }
            prop_assert_eq!(graph.edges(), edges.as_slice());
        }
    }

    #[test]
    fn the_square_root_free_test_agrees_with_the_norm_at_the_range_itself() {
        let mut answers = Vec::new();
        for lambda in [0.3, 1.0, 1.9, 2.0, 7.77] {
            let range = SensingRange::new(lambda);
            let odd = [
                f64::NAN,
                f64::INFINITY,
                0.0,
                -0.0,
                f64::MAX,
                0.25 * lambda * lambda,
            ];
            range.senses_squared(&odd, &mut answers);
            let one_by_one: Vec<bool> = odd
                .iter()
                .map(|&s| range.senses(Vec3::zeros(), Vec3::new(s.sqrt(), 0.0, 0.0)))
                .collect();
            assert_eq!(answers, one_by_one, "lambda {lambda}");
            for angle in [0.0, 0.3, 1.1, 2.5] {
                let dir = p2(f64::cos(angle), f64::sin(angle));
                let mut d = lambda * (1.0 - 1e-8);
                // Every representable distance across the band, one ulp at a time near lambda.
                while d < lambda * (1.0 + 1e-8) {
                    let (from, to) = (p2(0.25, -3.0), p2(0.25, -3.0) + dir * d);
                    assert_eq!(
                        range.senses(from, to),
                        range.reaches((to - from).norm()),
                        "lambda {lambda}, distance {d}"
                    );
                    let v = to - from;
                    range.senses_squared(&[v.x * v.x + v.y * v.y + v.z * v.z], &mut answers);
                    assert_eq!(answers, [range.senses(from, to)], "lambda {lambda}, {d}");
                    let step = if (d - lambda).abs() < 1e-12 * lambda {
                        1
                    } else {
                        1 << 20
                    };
                    d = f64::from_bits(d.to_bits() + step);
                }
            }
        }
    }

    #[test]
    fn pairs_exactly_at_range_across_cell_borders_and_odd_coordinates() {
        let range = SensingRange::new(1.0);
        let pos = [
            p2(0.0, 0.0),
            p2(1.0, 0.0),  // exactly at range, next cell
            p2(-1.0, 0.0), // exactly at range, cell -1
            p2(0.6, 0.8),  // exactly at range diagonally
            p2(2.0, 0.0),  // two cells away, in range of agent 1
            p2(f64::NAN, 0.0),
            p2(f64::INFINITY, 0.0),
            p2(-0.0, -1e-300),
            // Two at one place in the saturated last row and column of the grid, and one in
            // the first.
            p2(1e300, 1e300),
            p2(1e300, 1e300),
            p2(-1e300, -1e300),
            p2(-1e300, -1e300),
        ];
        assert_eq!(range.edges(&pos), all_pairs(range, &pos));
        assert!(range.edges(&pos).contains(&(0, 1)) && range.edges(&pos).contains(&(1, 4)));
        assert!(range.edges(&pos).contains(&(8, 9)) && range.edges(&pos).contains(&(10, 11)));
        assert_eq!(neighbours(range, &pos, 8), vec![9], "each neighbour once");
        assert_eq!(
            neighbours(range, &pos, 5),
            Vec::<usize>::new(),
            "NaN senses nothing"
        );
    }
}
