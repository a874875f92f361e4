//! Clarabel on the follower's QP, set up once and updated in place each tick.

use super::{QpProblem, QpSolution, QpSolver};
use alloc::vec;
use alloc::vec::Vec;
use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSolver, IPSolver, NonnegativeConeT, SecondOrderConeT, SolverStatus,
    SupportedConeT,
};
use swarm_types::bounds::{LimitKind, ThrustLimit};
use swarm_types::messages::QpStatus;
use swarm_types::{InputLimit, Vector};

/// Settings tight enough that Clarabel agrees with the exact projection within 1e-6
/// (the defaults, 1e-8, miss it on ~0.1 % of problems near the boundary).
/// Clarabel's interior point cannot certify 1e-12 on the second-order cone (it stops at
/// AlmostSolved) and, on about one random instance in ten thousand, not 1e-10 either, stopping
/// at AlmostSolved after a dozen iterations with the answer near the closed form all the same:
/// within 5e-6 on most, and on about one in 10^5 1e-5 to 3e-5 off (1.4e-5 and 2.8e-5 seen in
/// some 500 000 random instances, the acceleration's units): on the cone AlmostSolved counts
/// as solved.
const TOL_CONE: f64 = 1e-10;

pub(super) fn settings(shape: Option<LimitKind>) -> DefaultSettings<f64> {
    let cone = matches!(shape, Some(LimitKind::Norm | LimitKind::Thrust));
    let tol = if cone { TOL_CONE } else { 1e-12 };
    DefaultSettings {
        verbose: false,
        presolve_enable: false, // data updates need the problem structure untouched
        input_sparse_dropzeros: false,
        tol_gap_abs: tol,
        tol_gap_rel: tol,
        tol_feas: tol,
        tol_ktratio: 1e-10,
        // At the default 0.99 the interior-point iteration can jam on box-bounded instances
        // (MaxIterations 0.1 off the optimum; see the qp tests); 0.9 converges on all tested.
        max_step_fraction: 0.9,
        ..DefaultSettings::default()
    }
}

/// Clarabel on the QP with a fixed sparsity pattern: `P = I`, row 0 of `A` the half-space
/// (`-a . q + s = -c`, `s >= 0`), then the bounds: rows `1..=2D` a box (upper bounds, then
/// lower), or rows `1..=D+1` the second-order cone `(r, q)` of the ball `|q| <= r`. Each solve
/// writes the new numbers into the existing solver (`update_q/A/b`), without new setup.
pub struct ClarabelQp<const D: usize> {
    solver: DefaultSolver<f64>,
    shape: Option<LimitKind>,
    // Fixed-length buffers, written in place each solve (Clarabel's update API takes Vecs).
    q: Vec<f64>,
    a_values: Vec<f64>,
    b: Vec<f64>,
}

/// Column `k` of `A` as (row, value) pairs, the half-space's `-a_k` first (value -1 here).
///
/// The thrust set (space only) takes rows 1-8 with `w = q + g e_z`: row 1 the lift
/// `w_z >= a_min` (nonnegative); rows 2-5 the cone `(a_max, w)` of `|w| <= a_max`; rows 6-8 the
/// cone `(tan(theta) w_z, w_x, w_y)` of the tilt. Its `-tan(theta)` (row 6 of column 2) is
/// written with each problem.
fn column(shape: Option<LimitKind>, dimension: usize, k: usize) -> Vec<(usize, f64)> {
    match shape {
        Some(LimitKind::Box) => vec![(0, -1.0), (1 + k, 1.0), (1 + dimension + k, -1.0)],
        // s = b - A q = (r, q): row 1 is r alone, in b.
        Some(LimitKind::Norm) => vec![(0, -1.0), (2 + k, -1.0)],
        Some(LimitKind::Thrust) => match k {
            0 => vec![(0, -1.0), (3, -1.0), (7, -1.0)],
            1 => vec![(0, -1.0), (4, -1.0), (8, -1.0)],
            _ => vec![(0, -1.0), (1, -1.0), (5, -1.0), (6, -1.0)],
        },
        None => vec![(0, -1.0)],
    }
}

/// Where column `k`'s first entry (the half-space's) sits in `A`'s values.
fn column_start(shape: Option<LimitKind>, k: usize) -> usize {
    match shape {
        // Three entries in each column before it (the thrust set's column 2, with four, is last).
        Some(LimitKind::Box) | Some(LimitKind::Thrust) => 3 * k,
        Some(LimitKind::Norm) => 2 * k,
        None => k,
    }
}

/// `b` of the thrust set's eight rows (`s = b - A q`, `w = q + g e_z`): the lift
/// `w_z >= a_min`, the cone `(a_max, w)`, the tilt cone `(tan(theta) w_z, w_x, w_y)`.
pub(super) fn thrust_rows_b(t: &ThrustLimit) -> [f64; 8] {
    let g = t.gravity;
    [
        g - t.min_accel,
        t.max_accel,
        0.0,
        0.0,
        g,
        t.tan_tilt * g,
        0.0,
        0.0,
    ]
}

/// The index of the thrust set's `-tan(theta)` in `A`'s values (column 2's last).
const TILT_ENTRY: usize = 9;

impl<const D: usize> ClarabelQp<D> {
    /// Builds the solver for problems with bounds of `shape`, or without bounds.
    pub fn new(shape: Option<LimitKind>) -> Result<Self, clarabel::solver::SolverError> {
        let p = CscMatrix::new(D, D, (0..=D).collect(), (0..D).collect(), vec![1.0; D]);
        let (rows, b, cones): (usize, Vec<f64>, Vec<SupportedConeT<f64>>) = match shape {
            Some(LimitKind::Box) => {
                let mut b = vec![1.0; 1 + 2 * D];
                b[0] = -1.0;
                (1 + 2 * D, b, vec![NonnegativeConeT(1 + 2 * D)])
            }
            Some(LimitKind::Norm) => {
                let mut b = vec![0.0; 2 + D];
                b[..2].copy_from_slice(&[-1.0, 1.0]);
                (2 + D, b, vec![NonnegativeConeT(1), SecondOrderConeT(1 + D)])
            }
            // Placeholders near hover; each problem writes its own numbers (space only: the
            // structure has three columns).
            Some(LimitKind::Thrust) => (
                9,
                vec![-1.0, 1.0, 20.0, 0.0, 0.0, 10.0, 7.0, 0.0, 0.0],
                vec![
                    NonnegativeConeT(2),
                    SecondOrderConeT(4),
                    SecondOrderConeT(3),
                ],
            ),
            None => (1, vec![-1.0], vec![NonnegativeConeT(1)]),
        };
        let (mut colptr, mut rowval, mut nzval) = (vec![0], Vec::new(), Vec::new());
        for k in 0..D {
            for (row, value) in column(shape, D, k) {
                rowval.push(row);
                nzval.push(value);
            }
            colptr.push(rowval.len());
        }
        let a = CscMatrix::new(rows, D, colptr, rowval, nzval);
        let solver = DefaultSolver::new(&p, &[0.0; D], &a, &b, &cones, settings(shape))?;
        Ok(ClarabelQp {
            solver,
            shape,
            q: vec![0.0; D],
            a_values: a.nzval.clone(),
            b,
        })
    }

    /// Writes `p`'s numbers into the fixed structure; `false` if it cannot hold them.
    fn write(&mut self, p: &QpProblem<D>) -> bool {
        let a = p.constraint.normal;
        for k in 0..D {
            self.q[k] = -p.nominal[k];
        }
        self.b[0] = -p.constraint.offset;
        match (self.shape, p.bounds) {
            (Some(LimitKind::Box), Some(InputLimit::Box(bx))) => {
                for k in 0..D {
                    self.b[1 + k] = bx.upper[k];
                    self.b[1 + D + k] = -bx.lower[k];
                }
            }
            (Some(LimitKind::Norm), Some(InputLimit::Norm { radius })) => self.b[1] = radius,
            (Some(LimitKind::Thrust), Some(InputLimit::Thrust(t))) if D == 3 => {
                self.b[1..].copy_from_slice(&thrust_rows_b(&t));
                self.a_values[TILT_ENTRY] = -t.tan_tilt;
            }
            (None, None) => {}
            // Built for other bounds: the fixed structure cannot hold this problem.
            _ => return false,
        }
        for k in 0..D {
            self.a_values[column_start(self.shape, k)] = -a[k];
        }
        true
    }
}

/// Writes a problem's new numbers (`q`, `A`'s values, `b`) into a solver set up once and
/// solves it; `None` when Clarabel refuses them.
#[allow(clippy::ptr_arg)] // Clarabel's update API takes Vecs
pub(super) fn solve_updated(
    solver: &mut DefaultSolver<f64>,
    q: &Vec<f64>,
    a_values: &Vec<f64>,
    b: &Vec<f64>,
) -> Option<SolverStatus> {
    solver
        .update_q(q)
        .and_then(|_| solver.update_A(a_values))
        .and_then(|_| solver.update_b(b))
        .ok()?;
    solver.solve();
    Some(solver.solution.status)
}

impl<const D: usize> QpSolver<D> for ClarabelQp<D> {
    fn solve(&mut self, p: &QpProblem<D>) -> QpSolution<D> {
        let rejected = QpSolution {
            input: p.nominal,
            status: QpStatus::DataRejected,
        };
        if !self.write(p) {
            return rejected;
        }
        let Some(status) = solve_updated(&mut self.solver, &self.q, &self.a_values, &self.b) else {
            return rejected;
        };
        let x = &self.solver.solution.x;
        QpSolution {
            input: Vector::<D>::from_fn(|k, _| x[k]),
            status: match status {
                SolverStatus::Solved => QpStatus::Optimal,
                SolverStatus::AlmostSolved
                    if matches!(self.shape, Some(LimitKind::Norm | LimitKind::Thrust)) =>
                {
                    QpStatus::Optimal
                }
                _ => QpStatus::NotConverged,
            },
        }
    }
}
