//! Clarabel on the follower's QP, set up once and updated in place each tick.

use super::{QpProblem, QpSolution, QpSolver};
use alloc::vec;
use alloc::vec::Vec;
use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus, SupportedConeT,
};
use swarm_types::messages::QpStatus;
use swarm_types::Vec2;

/// Settings tight enough that Clarabel agrees with the exact projection within 1e-6
/// (the defaults, 1e-8, miss it on ~0.1 % of problems near the boundary).
fn settings() -> DefaultSettings<f64> {
    DefaultSettings {
        verbose: false,
        presolve_enable: false, // data updates need the problem structure untouched
        input_sparse_dropzeros: false,
        tol_gap_abs: 1e-12,
        tol_gap_rel: 1e-12,
        tol_feas: 1e-12,
        tol_ktratio: 1e-10,
        // At the default 0.99 the interior-point iteration can jam on box-bounded instances
        // (MaxIterations 0.1 off the optimum; see the qp tests); 0.9 converges on all tested.
        max_step_fraction: 0.9,
        ..DefaultSettings::default()
    }
}

/// Clarabel on the QP with a fixed sparsity pattern: `P = I`, row 0 of `A` the half-space
/// (`-a . q + s = -c`, `s >= 0`), rows 1-4 the box when there is one. Each solve writes the
/// new numbers into the existing solver (`update_q/A/b`), without new setup.
pub struct ClarabelQp {
    solver: DefaultSolver<f64>,
    has_box: bool,
    // Fixed-length buffers, written in place each solve (Clarabel's update API takes Vecs).
    q: Vec<f64>,
    a_values: Vec<f64>,
    b: Vec<f64>,
}

impl ClarabelQp {
    /// Builds the solver for problems with (`with_box`) or without input bounds.
    pub fn new(with_box: bool) -> Result<Self, clarabel::solver::SolverError> {
        let p = CscMatrix::new(2, 2, vec![0, 1, 2], vec![0, 1], vec![1.0, 1.0]);
        let (a, b, rows) = if with_box {
            // Column 0: rows 0 (-a0), 1 (+1), 3 (-1); column 1: rows 0 (-a1), 2 (+1), 4 (-1).
            let a = CscMatrix::new(
                5,
                2,
                vec![0, 3, 6],
                vec![0, 1, 3, 0, 2, 4],
                vec![-1.0, 1.0, -1.0, -1.0, 1.0, -1.0],
            );
            (a, vec![-1.0, 1.0, 1.0, 1.0, 1.0], 5)
        } else {
            (
                CscMatrix::new(1, 2, vec![0, 1, 2], vec![0, 0], vec![-1.0, -1.0]),
                vec![-1.0],
                1,
            )
        };
        let cones: [SupportedConeT<f64>; 1] = [NonnegativeConeT(rows)];
        let solver = DefaultSolver::new(&p, &[0.0, 0.0], &a, &b, &cones, settings())?;
        Ok(ClarabelQp {
            solver,
            has_box: with_box,
            q: vec![0.0; 2],
            a_values: a.nzval.clone(),
            b,
        })
    }
}

impl QpSolver for ClarabelQp {
    fn solve(&mut self, p: &QpProblem) -> QpSolution {
        let a = p.constraint.normal;
        self.q.copy_from_slice(&[-p.nominal.x, -p.nominal.y]);
        self.b[0] = -p.constraint.offset;
        if self.has_box {
            let Some(bx) = p.bounds else {
                // Built for a box, given none: the fixed structure cannot hold this problem.
                return QpSolution {
                    input: p.nominal,
                    status: QpStatus::DataRejected,
                };
            };
            self.a_values[0] = -a.x;
            self.a_values[3] = -a.y;
            self.b[1..5].copy_from_slice(&[bx.upper.x, bx.upper.y, -bx.lower.x, -bx.lower.y]);
        } else {
            self.a_values[0] = -a.x;
            self.a_values[1] = -a.y;
        }
        let updated = self
            .solver
            .update_q(&self.q)
            .and_then(|_| self.solver.update_A(&self.a_values))
            .and_then(|_| self.solver.update_b(&self.b));
        if updated.is_err() {
            return QpSolution {
                input: p.nominal,
                status: QpStatus::DataRejected,
            };
        }
        self.solver.solve();
        let x = &self.solver.solution.x;
        QpSolution {
            input: Vec2::new(x[0], x[1]),
            status: match self.solver.solution.status {
                SolverStatus::Solved => QpStatus::Optimal,
                _ => QpStatus::NotConverged,
            },
        }
    }
}
