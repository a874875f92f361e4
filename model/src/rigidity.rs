//! The rigidity monitor at any size. `B_ff` (paper eq. 2, the followers' block of the bearing
//! Laplacian) is assembled sparse, one `d x d` block per sensed edge (`d` = 2 in the plane, 3 in
//! space), and factored `L D L^T` by
//! faer's sparse Cholesky with an AMD fill-reducing ordering; the symbolic analysis is kept while
//! the sparsity pattern (the sensed topology among followers) is unchanged. From the factor:
//! `log10|det B_ff|` (the sum of `log10 d_i`) and the smallest eigenvalue by inverse iteration,
//! warm-started from the last eigenvector. The pattern holds every follower pair sensed since it
//! was last reset (explicit zeros where a link is down now), so links that come and go, as they
//! do at the edge of sensing range, do not force a new analysis.
//!
//! Rigidity is lost when `lambda_min(B_ff) <= RIGID_EIGENVALUE_RATIO * lambda_max(B_ff)`
//! (`lambda_max` bounded by Gershgorin's row sums, at most twice the largest degree since every
//! block is a projection). Unlike the determinant, which multiplies `dF` eigenvalues and drifts
//! with the swarm's size, this ratio means the same for 8 agents and for 10 000.

use crate::geometry::{bearing, projection_entry, Dimension, Vec3};

mod certificate;
use crate::sensing::{SensingGrid, SensingRange};
pub use certificate::ConstructionOrder;
use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::sparse::linalg::cholesky::supernodal::SupernodalLdltRef;
use faer::sparse::linalg::cholesky::{
    factorize_symbolic_cholesky, CholeskySymbolicParams, LdltRef, SymbolicCholesky,
    SymbolicCholeskyRaw, SymmetricOrdering,
};
use faer::sparse::linalg::SupernodalThreshold;
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{Conj, MatMut, Par, Side};

/// `B_ff` is singular for the monitor when its smallest eigenvalue is at most this fraction of
/// its largest: far below any rigid formation's margin, far above round-off of a rank deficiency.
pub const RIGID_EIGENVALUE_RATIO: f64 = 1e-9;
/// How far beyond the sensing range a new pattern looks for pairs about to be sensed, as a
/// multiple of the range. The look-ahead trades fill for analyses: in the plane the pairs within
/// 1.25 lambda (1.6 times the area) save more analyses than their fill costs; in space the same
/// factor takes in twice the volume and the factor's fill grows faster than the pairs, so the
/// pattern looks only just past the range (1 024 aerial agents, 10 s: 1.02 took 19.4 s, 1.25
/// took 29.4 s, exactly the range 21.2 s with 294 analyses).
pub fn pattern_lookahead(dimension: Dimension) -> f64 {
    match dimension {
        Dimension::Plane => 1.25,
        Dimension::Space => 1.02,
    }
}
/// Inverse iterations at most, and the relative change of the eigenvalue estimate that ends them.
const MAX_ITERATIONS: usize = 200;
const TOLERANCE: f64 = 1e-9;

/// One evaluation of the monitor.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rigidity {
    /// `log10|det B_ff|`, `-inf` when the factorization finds it singular (0 without followers).
    pub log10_det: f64,
    /// The smallest eigenvalue of `B_ff` (0 when singular).
    pub min_eigenvalue: f64,
    /// Gershgorin's bound on the largest.
    pub max_eigenvalue_bound: f64,
    /// [`RIGID_EIGENVALUE_RATIO`] crossed, or the factorization failed.
    pub lost: bool,
}

/// Keeps the sparse pattern, its symbolic factorization and the buffers between evaluations.
pub struct RigidityMonitor {
    /// Follower slot of each agent index.
    slot: Vec<Option<usize>>,
    /// `d F`, the size of `B_ff`.
    n: usize,
    /// The block size `d`, of the monitor's `dimension`.
    d: usize,
    dimension: Dimension,
    /// Per follower, the `d (d + 1) / 2` entries of its diagonal block's lower triangle (in
    /// [`diagonal_entries`] order), as indices into `values`; per pattern pair, the `d^2`
    /// entries of its block (row-major), pairs in their stored number's order.
    diagonal_slots: Vec<usize>,
    pair_slots: Vec<usize>,
    /// Follower pairs `(a, b)`, `a > b`, in the pattern, and those sensed now.
    pattern_pairs: Vec<(usize, usize)>,
    /// The pattern's pairs as agent indices `(i, j)`, `i < j`, sorted (the order edges come in,
    /// so assembly walks both lists together), with the number their slots are stored under.
    pattern_edges: Vec<((usize, usize), usize)>,
    /// Agent index of each follower slot.
    followers: Vec<usize>,
    current_pairs: Vec<(usize, usize)>,
    /// With a sensing range: a new pattern also covers the pairs within
    /// [`pattern_lookahead`] times it, about to come into range.
    lookahead: Option<SensingGrid>,
    /// faer's choice between its simplicial and supernodal factorizations (by flop count).
    factorization: SupernodalThreshold,
    col_ptr: Vec<usize>,
    row_idx: Vec<usize>,
    values: Vec<f64>,
    symbolic: Option<SymbolicCholesky<usize>>,
    /// The pattern `symbolic` was analysed for.
    analysed_col_ptr: Vec<usize>,
    analysed_row_idx: Vec<usize>,
    factor: Vec<f64>,
    /// faer's workspace for the numeric factorization and the solves, sized at each analysis:
    /// kept, so an evaluation does not map and fault in megabytes anew.
    scratch: MemBuffer,
    eigenvector: Vec<f64>,
    solution: Vec<f64>,
    row_sums: Vec<f64>,
    /// Symbolic analyses done, and reused.
    pub analyses: u64,
    pub reuses: u64,
}

/// Where each follower's diagonal block and each pattern pair's block sit in the values.
struct Slots<'a> {
    diagonal: &'a [usize],
    pairs: &'a [usize],
}

impl Slots<'_> {
    /// Adds the projection `P_g` of one edge to the diagonal blocks of its followers `ends` and
    /// subtracts it from their pair's block, `D` the block size (a constant, so the loops over
    /// the block's entries unroll).
    fn add_edge<const D: usize>(
        &self,
        values: &mut [f64],
        g: &Vec3,
        ends: [Option<usize>; 2],
        pair: Option<usize>,
    ) {
        let (per_diagonal, per_pair) = (D * (D + 1) / 2, D * D);
        for a in ends.into_iter().flatten() {
            let slots = &self.diagonal[per_diagonal * a..per_diagonal * (a + 1)];
            for (&slot, &(r, c)) in slots.iter().zip(diagonal_entries(D)) {
                values[slot] += projection_entry(g, r, c);
            }
        }
        if let Some(k) = pair {
            let slots = &self.pairs[per_pair * k..per_pair * (k + 1)];
            for (&slot, &(r, c)) in slots.iter().zip(block_entries(D)) {
                values[slot] -= projection_entry(g, r, c);
            }
        }
    }
}

/// The lower triangle of a `d x d` block, column by column, `(row, column)`, for `d` = 2, 3.
fn diagonal_entries(d: usize) -> &'static [(usize, usize)] {
    const PLANE: [(usize, usize); 3] = [(0, 0), (1, 0), (1, 1)];
    const SPACE: [(usize, usize); 6] = [(0, 0), (1, 0), (2, 0), (1, 1), (2, 1), (2, 2)];
    if d == 2 {
        &PLANE
    } else {
        &SPACE
    }
}

/// Every entry of a `d x d` block, row by row, for `d` = 2, 3.
fn block_entries(d: usize) -> &'static [(usize, usize)] {
    const PLANE: [(usize, usize); 4] = [(0, 0), (0, 1), (1, 0), (1, 1)];
    const SPACE: [(usize, usize); 9] = [
        (0, 0),
        (0, 1),
        (0, 2),
        (1, 0),
        (1, 1),
        (1, 2),
        (2, 0),
        (2, 1),
        (2, 2),
    ];
    if d == 2 {
        &PLANE
    } else {
        &SPACE
    }
}

impl RigidityMonitor {
    /// A monitor for a swarm of `agents` whose followers are at `followers` (agent indices).
    pub fn new(agents: usize, followers: &[usize], dimension: Dimension) -> RigidityMonitor {
        let mut slot = vec![None; agents];
        for (k, &f) in followers.iter().enumerate() {
            slot[f] = Some(k);
        }
        RigidityMonitor {
            slot,
            n: dimension.components() * followers.len(),
            d: dimension.components(),
            dimension,
            diagonal_slots: Vec::new(),
            pair_slots: Vec::new(),
            pattern_pairs: Vec::new(),
            pattern_edges: Vec::new(),
            followers: followers.to_vec(),
            current_pairs: Vec::new(),
            lookahead: None,
            factorization: SupernodalThreshold::AUTO,
            col_ptr: Vec::new(),
            row_idx: Vec::new(),
            values: Vec::new(),
            symbolic: None,
            analysed_col_ptr: Vec::new(),
            analysed_row_idx: Vec::new(),
            factor: Vec::new(),
            scratch: MemBuffer::new(StackReq::EMPTY),
            eigenvector: Vec::new(),
            solution: Vec::new(),
            row_sums: Vec::new(),
            analyses: 0,
            reuses: 0,
        }
    }

    /// A new pattern also covers the follower pairs a little beyond `range` (links about to
    /// form), so that a swarm moving in formation analyses its pattern rarely.
    pub fn anticipating(mut self, range: SensingRange) -> RigidityMonitor {
        let beyond = SensingRange::new(range.lambda() * pattern_lookahead(self.dimension));
        self.lookahead = Some(SensingGrid::for_dimension(beyond, self.dimension));
        self
    }

    /// `B_ff` of the graph `edges` on `positions`.
    pub fn evaluate(&mut self, positions: &[Vec3], edges: &[(usize, usize)]) -> Rigidity {
        if self.n == 0 {
            return Rigidity {
                log10_det: 0.0,
                min_eigenvalue: 0.0,
                max_eigenvalue_bound: 0.0,
                lost: false,
            };
        }
        self.assemble(positions, edges);
        let max_bound = self.gershgorin();
        let singular = Rigidity {
            log10_det: f64::NEG_INFINITY,
            min_eigenvalue: 0.0,
            max_eigenvalue_bound: max_bound,
            lost: true,
        };
        let Some(log10_det) = self.factorize() else {
            return singular;
        };
        let Some(min_eigenvalue) = self.smallest_eigenvalue() else {
            return singular;
        };
        Rigidity {
            log10_det,
            min_eigenvalue,
            max_eigenvalue_bound: max_bound,
            // NaN counts as lost too.
            lost: min_eigenvalue.partial_cmp(&(RIGID_EIGENVALUE_RATIO * max_bound))
                != Some(std::cmp::Ordering::Greater),
        }
    }

    /// `log10 |det B_ff|` of the graph `edges` on `positions` alone (`-inf` when singular): the
    /// factorization without the smallest eigenvalue, for a check of rank rather than margin.
    pub fn log10_det(&mut self, positions: &[Vec3], edges: &[(usize, usize)]) -> f64 {
        if self.n == 0 {
            return 0.0;
        }
        self.assemble(positions, edges);
        self.factorize().unwrap_or(f64::NEG_INFINITY)
    }

    /// The lower triangle of `B_ff` in compressed columns, on the pattern: every follower's
    /// diagonal block and the blocks of every pair in `pattern_pairs`. The structure (and
    /// where each block's entries sit in `values`) is built when the pattern changes; each
    /// evaluation then only adds the edges' projections into their slots.
    fn assemble(&mut self, positions: &[Vec3], edges: &[(usize, usize)]) {
        if !self.accumulate(positions, edges) {
            self.cover_pairs(positions, edges);
            self.build_structure();
            // Every pair of `edges` is in the pattern now.
            self.accumulate(positions, edges);
        }
    }

    /// Adds every edge's projection into `values`; false (and nothing usable) when an edge
    /// joins two followers whose pair is not in the pattern.
    fn accumulate(&mut self, positions: &[Vec3], edges: &[(usize, usize)]) -> bool {
        let d = self.d;
        if self.diagonal_slots.len() != d * (d + 1) / 2 * (self.n / d) {
            return false;
        }
        self.values.fill(0.0);
        // Edges in the all-pairs order (as the sensing grid lists them) are found by a cursor
        // into the equally sorted `pattern_edges` that only moves forward.
        let mut cursor = 0;
        for &(i, j) in edges {
            let (si, sj) = (self.slot[i], self.slot[j]);
            if si.is_none() && sj.is_none() {
                continue;
            }
            let off_diagonal = if si.is_some() && sj.is_some() {
                let key = (i.min(j), i.max(j));
                let pattern = &self.pattern_edges;
                while cursor < pattern.len() && pattern[cursor].0 < key {
                    cursor += 1;
                }
                match pattern.get(cursor) {
                    Some(&(at, k)) if at == key => Some(k),
                    // Edges out of order (allowed, only slower), or a pair not in the pattern.
                    _ => match pattern.binary_search_by(|e| e.0.cmp(&key)) {
                        Ok(found) => {
                            cursor = found;
                            Some(pattern[found].1)
                        }
                        Err(_) => return false,
                    },
                }
            } else {
                None
            };
            let Some(g) = bearing(&(positions[j] - positions[i])) else {
                continue;
            };
            let slots = Slots {
                diagonal: &self.diagonal_slots,
                pairs: &self.pair_slots,
            };
            match d {
                2 => slots.add_edge::<2>(&mut self.values, &g, [si, sj], off_diagonal),
                _ => slots.add_edge::<3>(&mut self.values, &g, [si, sj], off_diagonal),
            }
        }
        true
    }

    /// The compressed-column structure of the pattern, and where each block's entries are.
    fn build_structure(&mut self) {
        // The pairs are numbered in the order edges come in (by agent index), so that assembly
        // reads their slots in sequence rather than all over a megabyte.
        self.pattern_edges.clear();
        let followers = &self.followers;
        self.pattern_edges
            .extend(self.pattern_pairs.iter().enumerate().map(|(k, &(a, b))| {
                let (i, j) = (followers[a], followers[b]);
                ((i.min(j), i.max(j)), k)
            }));
        self.pattern_edges.sort_unstable();
        // (row, col, which block entry) for every stored entry; tags: diagonal block k entry e
        // as (k, e), the pair numbered p entry e as (F + p, e).
        let d = self.d;
        let (per_diagonal, per_pair) = (d * (d + 1) / 2, d * d);
        let f = self.n / d;
        let mut entries: Vec<(usize, usize, usize, usize)> = Vec::new();
        for k in 0..f {
            for (e, &(r, c)) in diagonal_entries(d).iter().enumerate() {
                entries.push((d * k + r, d * k + c, k, e));
            }
        }
        for (p, (_, k)) in self.pattern_edges.iter_mut().enumerate() {
            let (a, b) = self.pattern_pairs[*k];
            for (e, &(r, c)) in block_entries(d).iter().enumerate() {
                entries.push((d * a + r, d * b + c, f + p, e));
            }
            *k = p;
        }
        entries.sort_unstable_by_key(|x| (x.1, x.0));
        self.col_ptr.clear();
        self.row_idx.clear();
        self.col_ptr.push(0);
        self.diagonal_slots = vec![0; per_diagonal * f];
        self.pair_slots = vec![0; per_pair * self.pattern_pairs.len()];
        let mut col = 0;
        for (at, &(row, c, owner, e)) in entries.iter().enumerate() {
            while col < c {
                self.col_ptr.push(at);
                col += 1;
            }
            self.row_idx.push(row);
            if owner < f {
                self.diagonal_slots[per_diagonal * owner + e] = at;
            } else {
                self.pair_slots[per_pair * (owner - f) + e] = at;
            }
        }
        while col < self.n {
            self.col_ptr.push(entries.len());
            col += 1;
        }
        self.values = vec![0.0; entries.len()];
    }

    /// Makes the follower pairs of `edges` part of the pattern; starts the pattern anew from them
    /// when old pairs outnumber them (so the fill stays that of the current graph).
    fn cover_pairs(&mut self, positions: &[Vec3], edges: &[(usize, usize)]) {
        self.current_pairs.clear();
        for &(i, j) in edges {
            if let (Some(a), Some(b)) = (self.slot[i], self.slot[j]) {
                self.current_pairs.push((a.max(b), a.min(b)));
            }
        }
        self.current_pairs.sort_unstable();
        self.current_pairs.dedup();
        if self.pattern_pairs.len() <= 2 * self.current_pairs.len() + 64 {
            self.pattern_pairs.extend_from_slice(&self.current_pairs);
        } else {
            self.pattern_pairs.clone_from(&self.current_pairs);
        }
        if let Some(grid) = self.lookahead.as_mut() {
            grid.rebuild(positions);
            let (slot, pairs) = (&self.slot, &mut self.pattern_pairs);
            for i in 0..positions.len() {
                let Some(a) = slot[i] else { continue };
                grid.for_each_neighbour(positions, i, |j| {
                    if let Some(b) = slot[j].filter(|&b| b < a) {
                        pairs.push((a, b));
                    }
                });
            }
        }
        self.pattern_pairs.sort_unstable();
        self.pattern_pairs.dedup();
    }

    /// Largest absolute row sum of the symmetric matrix (from its lower triangle).
    fn gershgorin(&mut self) -> f64 {
        let sums = &mut self.row_sums;
        sums.clear();
        sums.resize(self.n, 0.0);
        for c in 0..self.n {
            for k in self.col_ptr[c]..self.col_ptr[c + 1] {
                let (r, v) = (self.row_idx[k], self.values[k].abs());
                sums[r] += v;
                if r != c {
                    sums[c] += v;
                }
            }
        }
        sums.iter().copied().fold(0.0, f64::max)
    }

    /// `L D L^T`, reusing the symbolic analysis of an unchanged pattern; `log10|det|`, or `None`
    /// when a pivot is not positive (`B_ff` is positive semi-definite: singular).
    fn factorize(&mut self) -> Option<f64> {
        let same = self
            .symbolic
            .as_ref()
            .is_some_and(|s| s.nrows() == self.n && self.factor.len() == s.len_val())
            && self.same_pattern();
        if same {
            self.reuses += 1;
        } else {
            // faer picks simplicial or supernodal from the flop count: supernodal (dense
            // kernels) wins from a few hundred agents on.
            let params = CholeskySymbolicParams {
                supernodal_flop_ratio_threshold: self.factorization,
                ..Default::default()
            };
            let pattern = SymbolicSparseColMatRef::new_checked(
                self.n,
                self.n,
                &self.col_ptr,
                None,
                &self.row_idx,
            );
            let symbolic =
                factorize_symbolic_cholesky(pattern, Side::Lower, SymmetricOrdering::Amd, params)
                    .ok()?;
            self.factor = vec![0.0; symbolic.len_val()];
            self.scratch = MemBuffer::new(StackReq::any_of(&[
                symbolic.factorize_numeric_ldlt_scratch::<f64>(Par::Seq, Default::default()),
                symbolic.solve_in_place_scratch::<f64>(1, Par::Seq),
            ]));
            self.symbolic = Some(symbolic);
            self.analyses += 1;
            self.remember_pattern();
        }
        let symbolic = self.symbolic.as_ref()?;
        let matrix = SparseColMatRef::new(
            SymbolicSparseColMatRef::new_checked(
                self.n,
                self.n,
                &self.col_ptr,
                None,
                &self.row_idx,
            ),
            &self.values,
        );
        symbolic
            .factorize_numeric_ldlt(
                &mut self.factor,
                matrix,
                Side::Lower,
                Default::default(),
                Par::Seq,
                MemStack::new(&mut self.scratch),
                Default::default(),
            )
            .ok()?;
        let mut log10_det = 0.0;
        let (mut largest, mut smallest) = (0.0f64, f64::INFINITY);
        let mut valid = true;
        let mut pivot = |d: f64| {
            valid &= d > 0.0 && d.is_finite();
            log10_det += d.log10();
            largest = largest.max(d);
            smallest = smallest.min(d);
        };
        match symbolic.raw() {
            // The first entry of each column of the simplicial factor is its pivot `d`.
            SymbolicCholeskyRaw::Simplicial(s) => {
                for &start in &s.col_ptr()[..self.n] {
                    pivot(self.factor[start]);
                }
            }
            // Each supernode's columns start with their diagonal block, `d` on its diagonal.
            SymbolicCholeskyRaw::Supernodal(s) => {
                let factor = SupernodalLdltRef::new(s, &self.factor);
                for k in 0..s.n_supernodes() {
                    let block = factor.supernode(k).val();
                    for c in 0..block.ncols() {
                        pivot(*block.get(c, c));
                    }
                }
            }
        }
        if !valid {
            return None;
        }
        // A pivot at round-off relative to the rest is a rank deficiency, whatever the sign.
        (smallest > f64::EPSILON * largest).then_some(log10_det)
    }

    fn same_pattern(&self) -> bool {
        self.analysed_col_ptr == self.col_ptr && self.analysed_row_idx == self.row_idx
    }

    fn remember_pattern(&mut self) {
        self.analysed_col_ptr.clone_from(&self.col_ptr);
        self.analysed_row_idx.clone_from(&self.row_idx);
    }

    /// Inverse iteration on the factor, from the last eigenvector (or a fixed start).
    fn smallest_eigenvalue(&mut self) -> Option<f64> {
        let symbolic = self.symbolic.as_ref()?;
        let ldlt = LdltRef::new(symbolic, &self.factor);
        if self.eigenvector.len() != self.n {
            // Not all equal: a start orthogonal to nothing in particular.
            self.eigenvector = (0..self.n).map(|k| 1.0 + (k % 7) as f64 * 0.1).collect();
        }
        normalize(&mut self.eigenvector)?;
        let mut estimate = f64::INFINITY;
        for _ in 0..MAX_ITERATIONS {
            self.solution.clone_from(&self.eigenvector);
            let rhs = MatMut::from_column_major_slice_mut(&mut self.solution, self.n, 1);
            ldlt.solve_in_place_with_conj(
                Conj::No,
                rhs,
                Par::Seq,
                MemStack::new(&mut self.scratch),
            );
            // Rayleigh quotient of B^-1 at the unit vector x: x.y = x^T B^-1 x.
            let xy: f64 = self
                .eigenvector
                .iter()
                .zip(&self.solution)
                .map(|(a, b)| a * b)
                .sum();
            let next = 1.0 / xy;
            std::mem::swap(&mut self.eigenvector, &mut self.solution);
            normalize(&mut self.eigenvector)?;
            let done = (next - estimate).abs() <= TOLERANCE * next.abs();
            estimate = next;
            if done {
                break;
            }
        }
        estimate.is_finite().then_some(estimate.max(0.0))
    }
}

fn normalize(v: &mut [f64]) -> Option<()> {
    let norm = v.iter().map(|x| x * x).sum::<f64>().sqrt();
    if norm.is_nan() || norm <= 0.0 || !norm.is_finite() {
        return None;
    }
    v.iter_mut().for_each(|x| *x /= norm);
    Some(())
}

#[cfg(test)]
mod tests;
