//! Clarabel on the QP with safety constraints ([`super::safe`]), set up once per robot in a few
//! sizes (up to [`MAX_SAFETY`] half-spaces) and updated in place each tick. The exact solver
//! takes boxes and balls; this one also takes a quadrotor's whole thrust set (two second-order
//! cones).

// The paper's Clarabel settings: they agree with the exact solver to 1e-6 here too (at 1e-9 they
// do not, and are no faster).
use super::clarabel_qp::{settings, solve_updated, thrust_rows_b};
use super::safe::{SafeProblem, SafeSolution, MAX_SAFETY};
use alloc::vec;
use alloc::vec::Vec;
use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSolver, NonnegativeConeT, SecondOrderConeT, SolverStatus, SupportedConeT,
};
use swarm_types::bounds::LimitKind;
use swarm_types::messages::QpStatus;
use swarm_types::{InputLimit, Vector};

/// How many safety half-spaces each of a robot's solvers has room for: a problem goes to the
/// smallest that holds it, since every row costs Clarabel time even when it is `0 >= -1`.
const CAPACITIES: [usize; 5] = [0, 4, 8, 16, MAX_SAFETY];

/// The bound rows after the polyhedral ones, in `s = b - A x` form with `x = (q, slack)`: how
/// many, their cones, and each row's entries on `q` (column, value) with its `b` for a limit of
/// that shape. The thrust set's rows are those of the paper's Clarabel QP (`w = q + g e_z`: the
/// lift, the cone `(a_max, w)`, the tilt cone `(tan(theta) w_z, w_x, w_y)`).
struct BoundRows {
    cones: Vec<SupportedConeT<f64>>,
    /// Per row: its entries on `q`.
    entries: Vec<Vec<(usize, f64)>>,
    b: Vec<f64>,
}

fn bound_rows<const D: usize>(limit: Option<&InputLimit<D>>) -> BoundRows {
    let axis = |k: usize, v: f64| vec![(k, v)];
    match limit {
        None => BoundRows {
            cones: vec![],
            entries: vec![],
            b: vec![],
        },
        Some(InputLimit::Box(bx)) => {
            let mut entries = Vec::new();
            let mut b = Vec::new();
            for k in 0..D {
                entries.push(axis(k, 1.0));
                b.push(bx.upper[k]);
                entries.push(axis(k, -1.0));
                b.push(-bx.lower[k]);
            }
            BoundRows {
                cones: vec![NonnegativeConeT(2 * D)],
                entries,
                b,
            }
        }
        Some(InputLimit::Norm { radius }) => {
            let mut entries = vec![vec![]];
            let mut b = vec![*radius];
            for k in 0..D {
                entries.push(axis(k, -1.0));
                b.push(0.0);
            }
            BoundRows {
                cones: vec![SecondOrderConeT(D + 1)],
                entries,
                b,
            }
        }
        Some(InputLimit::Thrust(t)) => {
            let z = D - 1;
            BoundRows {
                cones: vec![
                    NonnegativeConeT(1),
                    SecondOrderConeT(4),
                    SecondOrderConeT(3),
                ],
                entries: vec![
                    axis(z, -1.0),
                    vec![],
                    axis(0, -1.0),
                    axis(1, -1.0),
                    axis(z, -1.0),
                    axis(z, -t.tan_tilt),
                    axis(0, -1.0),
                    axis(1, -1.0),
                ],
                b: thrust_rows_b(t).to_vec(),
            }
        }
    }
}

/// Clarabel on [`SafeProblem`]s whose limit has one shape: one solver per entry of
/// [`CAPACITIES`], each set up once.
pub struct ClarabelSafeQp<const D: usize> {
    solvers: Vec<Fixed<D>>,
}

impl<const D: usize> ClarabelSafeQp<D> {
    /// The solvers for problems whose limit has the shape of `limit` (its numbers are written
    /// with each problem).
    pub fn new(limit: Option<InputLimit<D>>) -> Result<Self, clarabel::solver::SolverError> {
        let solvers = CAPACITIES
            .iter()
            .map(|&capacity| Fixed::new(limit, capacity))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(ClarabelSafeQp { solvers })
    }

    /// The minimiser, as [`SafeProblem::solve`] reports it.
    pub fn solve(&mut self, p: &SafeProblem<D>) -> SafeSolution<D> {
        match self.solvers.iter_mut().find(|s| s.capacity >= p.safety_len) {
            Some(solver) => solver.solve(p),
            None => SafeSolution {
                input: p.nominal,
                relaxation: 0.0,
                status: QpStatus::DataRejected,
            },
        }
    }
}

/// One Clarabel problem with room for `capacity` safety half-spaces: `P = I` on `x = (q, s)`,
/// `c = (-u_nom, w)`; rows the safety half-spaces (dense on `q`; one not in use is `0 >= -1`),
/// the reach half-space, `s >= 0`, then the bound rows.
struct Fixed<const D: usize> {
    capacity: usize,
    solver: DefaultSolver<f64>,
    shape: Option<LimitKind>,
    /// `A` as a dense row-major matrix of `rows x (D + 1)` and the CSC positions of its
    /// structural entries, so an update writes the dense matrix and gathers it.
    dense: Vec<f64>,
    pattern: Vec<usize>,
    a_values: Vec<f64>,
    b: Vec<f64>,
    linear: Vec<f64>,
    /// The limit whose numbers the bound rows hold (rewritten only when a problem brings
    /// another, so a tick allocates nothing).
    written_limit: Option<InputLimit<D>>,
}

impl<const D: usize> Fixed<D> {
    fn new(
        limit: Option<InputLimit<D>>,
        capacity: usize,
    ) -> Result<Self, clarabel::solver::SolverError> {
        let n = D + 1;
        let polyhedral = capacity + 2;
        let bounds = bound_rows(limit.as_ref());
        let rows = polyhedral + bounds.entries.len();
        let mut structural = vec![false; rows * n];
        // Every polyhedral row has the slack's column too: soft safety rows share it.
        for row in 0..polyhedral {
            for k in 0..=D {
                structural[row * n + k] = true;
            }
        }
        for (i, entries) in bounds.entries.iter().enumerate() {
            for &(k, _) in entries {
                structural[(polyhedral + i) * n + k] = true;
            }
        }
        let (mut colptr, mut rowval, mut pattern) = (vec![0], Vec::new(), Vec::new());
        for col in 0..n {
            for row in 0..rows {
                if structural[row * n + col] {
                    rowval.push(row);
                    pattern.push(row * n + col);
                }
            }
            colptr.push(rowval.len());
        }
        let mut qp = Fixed {
            capacity,
            solver: {
                let p = CscMatrix::new(n, n, (0..=n).collect(), (0..n).collect(), vec![1.0; n]);
                let a = CscMatrix::new(rows, n, colptr, rowval, vec![0.0; pattern.len()]);
                let mut cones = vec![NonnegativeConeT(polyhedral)];
                cones.extend(bounds.cones.iter().cloned());
                let mut b = vec![1.0; rows];
                b[polyhedral..].copy_from_slice(&bounds.b);
                DefaultSolver::new(
                    &p,
                    &vec![0.0; n],
                    &a,
                    &b,
                    &cones,
                    settings(limit_kind(&limit)),
                )?
            },
            shape: limit_kind(&limit),
            dense: vec![0.0; rows * n],
            a_values: vec![0.0; pattern.len()],
            pattern,
            b: vec![0.0; rows],
            linear: vec![0.0; n],
            written_limit: None,
        };
        qp.write_bounds(limit);
        Ok(qp)
    }

    fn write_bounds(&mut self, limit: Option<InputLimit<D>>) {
        let n = D + 1;
        let polyhedral = self.capacity + 2;
        let bounds = bound_rows(limit.as_ref());
        for (i, entries) in bounds.entries.iter().enumerate() {
            for &(k, v) in entries {
                self.dense[(polyhedral + i) * n + k] = v;
            }
        }
        self.b[polyhedral..].copy_from_slice(&bounds.b);
        self.written_limit = limit;
    }

    /// Writes `p`'s numbers into the fixed structure; `false` if it cannot hold them.
    fn write(&mut self, p: &SafeProblem<D>) -> bool {
        if limit_kind(&p.limit) != self.shape || p.safety_len > self.capacity {
            return false;
        }
        let n = D + 1;
        let (capacity, reach_row, slack_row) = (self.capacity, self.capacity, self.capacity + 1);
        let mut row = |r: usize, normal: Option<&Vector<D>>, slack: f64, b: f64| {
            for k in 0..D {
                self.dense[r * n + k] = normal.map_or(0.0, |a| -a[k]);
            }
            self.dense[r * n + D] = slack;
            self.b[r] = b;
        };
        let shared = if p.soft_safety { -1.0 } else { 0.0 };
        for (r, h) in p.safety[..p.safety_len].iter().enumerate() {
            row(r, Some(&h.normal), shared, -h.offset);
        }
        for r in p.safety_len..capacity {
            row(r, None, 0.0, 1.0);
        }
        match p.reach.as_ref().filter(|_| !p.soft_safety) {
            Some(h) => row(reach_row, Some(&h.normal), -1.0, -h.offset),
            None => row(reach_row, None, -1.0, 1.0),
        }
        row(slack_row, None, -1.0, 0.0);
        if p.limit != self.written_limit {
            self.write_bounds(p.limit);
        }
        for (value, &at) in self.a_values.iter_mut().zip(&self.pattern) {
            *value = self.dense[at];
        }
        for k in 0..D {
            self.linear[k] = -p.nominal[k];
        }
        self.linear[D] = p.relaxation_weight;
        true
    }

    fn solve(&mut self, p: &SafeProblem<D>) -> SafeSolution<D> {
        let rejected = SafeSolution {
            input: p.nominal,
            relaxation: 0.0,
            status: QpStatus::DataRejected,
        };
        if !self.write(p) {
            return rejected;
        }
        let Some(status) = solve_updated(&mut self.solver, &self.linear, &self.a_values, &self.b)
        else {
            return rejected;
        };
        let x = &self.solver.solution.x;
        let cone = matches!(self.shape, Some(LimitKind::Norm | LimitKind::Thrust));
        let status = match status {
            SolverStatus::Solved => QpStatus::Optimal,
            SolverStatus::AlmostSolved if cone => QpStatus::Optimal,
            SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
                return SafeSolution {
                    status: QpStatus::InfeasibleInBounds,
                    ..rejected
                }
            }
            _ => QpStatus::NotConverged,
        };
        SafeSolution {
            input: Vector::<D>::from_fn(|k, _| x[k]),
            relaxation: x[D].max(0.0),
            status,
        }
    }
}

fn limit_kind<const D: usize>(limit: &Option<InputLimit<D>>) -> Option<LimitKind> {
    limit.as_ref().map(|l| l.kind())
}
