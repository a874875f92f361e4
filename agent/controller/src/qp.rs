//! The follower's QP (paper eq. 17): `min 1/2 ||q - u_nom||^2` subject to one reach-CBF
//! half-space and, optionally, box bounds on the input. Two solvers: the exact closed form
//! (projection) and Clarabel, built once and updated in place each tick.

use crate::cbf::HalfSpace;
use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus, SupportedConeT,
};
use swarm_model::messages::QpStatus;
use swarm_model::scenario::QpSolverKind;
use swarm_model::{InputBox, Vec2};

/// One QP instance. The caller guarantees it is feasible (see [`is_feasible`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct QpProblem {
    pub nominal: Vec2,
    pub constraint: HalfSpace,
    pub bounds: Option<InputBox>,
}

/// A solver's answer. Unless `status` is [`QpStatus::Optimal`] the input is the best point the
/// solver has, and the caller decides what to do with it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct QpSolution {
    pub input: Vec2,
    pub status: QpStatus,
}

impl QpSolution {
    /// Whether the solver reported an optimum.
    pub fn converged(&self) -> bool {
        self.status == QpStatus::Optimal
    }
}

/// Computes the minimiser of a [`QpProblem`].
pub trait QpSolver {
    fn solve(&mut self, problem: &QpProblem) -> QpSolution;
}

/// Whether some input in the bounds satisfies the half-space.
pub fn is_feasible(constraint: &HalfSpace, bounds: Option<&InputBox>) -> bool {
    match bounds {
        None => constraint.normal.norm() > 0.0 || constraint.offset <= 0.0,
        Some(b) => constraint.normal.dot(&best_in_box(constraint, b)) >= constraint.offset,
    }
}

/// The corner of the box that does most for the half-space (its support point).
pub fn best_in_box(constraint: &HalfSpace, b: &InputBox) -> Vec2 {
    let pick = |n: f64, lo: f64, hi: f64| if n >= 0.0 { hi } else { lo };
    Vec2::new(
        pick(constraint.normal.x, b.lower.x, b.upper.x),
        pick(constraint.normal.y, b.lower.y, b.upper.y),
    )
}

/// The exact minimiser. The KKT conditions give `q(l) = clip(u_nom + l a)` for the
/// multiplier `l >= 0` of the half-space `a . q >= c`; `phi(l) = a . q(l)` is continuous,
/// piecewise linear and non-decreasing, so `l` is found exactly between its breakpoints.
/// Without bounds this is the projection `u_nom + max(0, c - a.u_nom) / |a|^2 a`.
#[derive(Clone, Copy, Debug, Default)]
pub struct ProjectionSolver;

impl QpSolver for ProjectionSolver {
    fn solve(&mut self, p: &QpProblem) -> QpSolution {
        let a = p.constraint.normal;
        let c = p.constraint.offset;
        let clip = |q: Vec2| p.bounds.map_or(q, |b| b.clamp(q));
        let at = |l: f64| clip(p.nominal + a * l);
        let phi = |l: f64| a.dot(&at(l));
        if phi(0.0) >= c {
            return QpSolution {
                input: at(0.0),
                status: QpStatus::Optimal,
            };
        }
        // Breakpoints: where a component of u_nom + l a reaches a bound (at most 4).
        let mut breaks = [f64::INFINITY; 4];
        if let Some(b) = p.bounds {
            for k in 0..2 {
                if a[k] != 0.0 {
                    breaks[2 * k] = (b.lower[k] - p.nominal[k]) / a[k];
                    breaks[2 * k + 1] = (b.upper[k] - p.nominal[k]) / a[k];
                }
            }
        }
        breaks.sort_by(f64::total_cmp);
        let mut left = 0.0;
        for &right in breaks.iter().filter(|&&l| l > 0.0) {
            if !right.is_finite() {
                break;
            }
            let (f_left, f_right) = (phi(left), phi(right));
            if f_right >= c {
                let l = left + (c - f_left) * (right - left) / (f_right - f_left);
                return QpSolution {
                    input: at(l),
                    status: QpStatus::Optimal,
                };
            }
            left = right;
        }
        // Past the last breakpoint phi grows with the slope of the free components.
        let slope: f64 = (0..2)
            .filter(|&k| {
                let q = at(left + 1.0)[k];
                p.bounds.is_none_or(|b| q > b.lower[k] && q < b.upper[k])
            })
            .map(|k| a[k] * a[k])
            .sum();
        if slope > 0.0 {
            let l = left + (c - phi(left)) / slope;
            return QpSolution {
                input: at(l),
                status: QpStatus::Optimal,
            };
        }
        QpSolution {
            input: at(left),
            status: QpStatus::NotConverged,
        }
    }
}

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

/// The solver a scenario asks for, built for problems with (`with_box`) or without bounds.
pub fn solver_for(
    kind: QpSolverKind,
    with_box: bool,
) -> Result<Box<dyn QpSolver>, clarabel::solver::SolverError> {
    Ok(match kind {
        QpSolverKind::Projection => Box::new(ProjectionSolver),
        QpSolverKind::Clarabel => Box::new(ClarabelQp::new(with_box)?),
    })
}

#[cfg(test)]
mod tests;
