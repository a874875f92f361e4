//! Clarabel on the follower's QP, set up once and updated in place each tick.

use super::{QpProblem, QpSolution, QpSolver};
use alloc::vec;
use alloc::vec::Vec;
use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSolver, IPSolver, NonnegativeConeT, SecondOrderConeT, SolverStatus,
    SupportedConeT,
};
use swarm_types::config::BoundShape;
use swarm_types::messages::QpStatus;
use swarm_types::{InputLimit, Vec2};

/// Settings tight enough that Clarabel agrees with the exact projection within 1e-6
/// (the defaults, 1e-8, miss it on ~0.1 % of problems near the boundary).
/// Clarabel's interior point cannot certify 1e-12 on the second-order cone (it stops at
/// AlmostSolved) and, on about one random instance in ten thousand, not 1e-10 either, stopping
/// at AlmostSolved after a dozen iterations with the answer within 5e-6 of the closed form all
/// the same (tested on 40 000 random instances): on the cone AlmostSolved counts as solved.
const TOL_CONE: f64 = 1e-10;

fn settings(shape: Option<BoundShape>) -> DefaultSettings<f64> {
    let cone = shape == Some(BoundShape::Norm);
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
/// (`-a . q + s = -c`, `s >= 0`), then the bounds: rows 1-4 a box, or rows 1-3 the
/// second-order cone `(r, q)` of the ball `|q| <= r`. Each solve writes the new numbers into
/// the existing solver (`update_q/A/b`), without new setup.
pub struct ClarabelQp {
    solver: DefaultSolver<f64>,
    shape: Option<BoundShape>,
    // Fixed-length buffers, written in place each solve (Clarabel's update API takes Vecs).
    q: Vec<f64>,
    a_values: Vec<f64>,
    b: Vec<f64>,
}

impl ClarabelQp {
    /// Builds the solver for problems with bounds of `shape`, or without bounds.
    pub fn new(shape: Option<BoundShape>) -> Result<Self, clarabel::solver::SolverError> {
        let p = CscMatrix::new(2, 2, vec![0, 1, 2], vec![0, 1], vec![1.0, 1.0]);
        let (a, b, cones): (_, _, Vec<SupportedConeT<f64>>) = match shape {
            // Column 0: rows 0 (-a0), 1 (+1), 3 (-1); column 1: rows 0 (-a1), 2 (+1), 4 (-1).
            Some(BoundShape::Box) => (
                CscMatrix::new(
                    5,
                    2,
                    vec![0, 3, 6],
                    vec![0, 1, 3, 0, 2, 4],
                    vec![-1.0, 1.0, -1.0, -1.0, 1.0, -1.0],
                ),
                vec![-1.0, 1.0, 1.0, 1.0, 1.0],
                vec![NonnegativeConeT(5)],
            ),
            // s = b - A q = (r, q_0, q_1) in the cone: column 0 rows 0 (-a0), 2 (-1); column 1
            // rows 0 (-a1), 3 (-1); row 1 is r alone, in b.
            Some(BoundShape::Norm) => (
                CscMatrix::new(
                    4,
                    2,
                    vec![0, 2, 4],
                    vec![0, 2, 0, 3],
                    vec![-1.0, -1.0, -1.0, -1.0],
                ),
                vec![-1.0, 1.0, 0.0, 0.0],
                vec![NonnegativeConeT(1), SecondOrderConeT(3)],
            ),
            None => (
                CscMatrix::new(1, 2, vec![0, 1, 2], vec![0, 0], vec![-1.0, -1.0]),
                vec![-1.0],
                vec![NonnegativeConeT(1)],
            ),
        };
        let solver = DefaultSolver::new(&p, &[0.0, 0.0], &a, &b, &cones, settings(shape))?;
        Ok(ClarabelQp {
            solver,
            shape,
            q: vec![0.0; 2],
            a_values: a.nzval.clone(),
            b,
        })
    }

    /// Writes `p`'s numbers into the fixed structure; `false` if it cannot hold them.
    fn write(&mut self, p: &QpProblem) -> bool {
        let a = p.constraint.normal;
        self.q.copy_from_slice(&[-p.nominal.x, -p.nominal.y]);
        self.b[0] = -p.constraint.offset;
        match (self.shape, p.bounds) {
            (Some(BoundShape::Box), Some(InputLimit::Box(bx))) => {
                self.a_values[0] = -a.x;
                self.a_values[3] = -a.y;
                self.b[1..5].copy_from_slice(&[bx.upper.x, bx.upper.y, -bx.lower.x, -bx.lower.y]);
            }
            (Some(BoundShape::Norm), Some(InputLimit::Norm { radius })) => {
                self.a_values[0] = -a.x;
                self.a_values[2] = -a.y;
                self.b[1] = radius;
            }
            (None, None) => {
                self.a_values[0] = -a.x;
                self.a_values[1] = -a.y;
            }
            // Built for other bounds: the fixed structure cannot hold this problem.
            _ => return false,
        }
        true
    }
}

impl QpSolver for ClarabelQp {
    fn solve(&mut self, p: &QpProblem) -> QpSolution {
        let rejected = QpSolution {
            input: p.nominal,
            status: QpStatus::DataRejected,
        };
        if !self.write(p) {
            return rejected;
        }
        let updated = self
            .solver
            .update_q(&self.q)
            .and_then(|_| self.solver.update_A(&self.a_values))
            .and_then(|_| self.solver.update_b(&self.b));
        if updated.is_err() {
            return rejected;
        }
        self.solver.solve();
        let x = &self.solver.solution.x;
        QpSolution {
            input: Vec2::new(x[0], x[1]),
            status: match self.solver.solution.status {
                SolverStatus::Solved => QpStatus::Optimal,
                SolverStatus::AlmostSolved if self.shape == Some(BoundShape::Norm) => {
                    QpStatus::Optimal
                }
                _ => QpStatus::NotConverged,
            },
        }
    }
}
