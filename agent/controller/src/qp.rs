//! The follower's QP (paper eq. 17): `min 1/2 ||q - u_nom||^2` subject to one reach-CBF
//! half-space and, optionally, box bounds on the input. Two solvers: the exact closed form
//! (projection) and Clarabel, built once and updated in place each tick.

#[cfg(feature = "clarabel")]
mod clarabel_qp;

#[cfg(feature = "clarabel")]
pub use clarabel_qp::ClarabelQp;

use crate::cbf::HalfSpace;
use crate::ControllerError;
use swarm_types::config::QpSolverKind;
#[allow(unused_imports)]
use swarm_types::float::*;
use swarm_types::messages::QpStatus;
use swarm_types::{InputBox, Vec2};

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
        // Unstable is exact here: values equal under total_cmp are the same bits.
        breaks.sort_unstable_by(f64::total_cmp);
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

/// The solver a follower runs: an enum rather than a boxed trait object, so a controller
/// without the heap holds one.
pub enum FollowerQp {
    Projection(ProjectionSolver),
    #[cfg(feature = "clarabel")]
    Clarabel(alloc::boxed::Box<ClarabelQp>),
}

impl QpSolver for FollowerQp {
    fn solve(&mut self, problem: &QpProblem) -> QpSolution {
        match self {
            FollowerQp::Projection(s) => s.solve(problem),
            #[cfg(feature = "clarabel")]
            FollowerQp::Clarabel(s) => s.solve(problem),
        }
    }
}

/// The solver a scenario asks for, built for agent `id`'s problems with (`with_box`) or
/// without bounds.
pub fn solver_for(
    kind: QpSolverKind,
    with_box: bool,
    id: u32,
) -> Result<FollowerQp, ControllerError> {
    match kind {
        QpSolverKind::Projection => Ok(FollowerQp::Projection(ProjectionSolver)),
        #[cfg(feature = "clarabel")]
        QpSolverKind::Clarabel => ClarabelQp::new(with_box)
            .map(|s| FollowerQp::Clarabel(alloc::boxed::Box::new(s)))
            .map_err(|source| ControllerError::Solver { id, source }),
        #[cfg(not(feature = "clarabel"))]
        QpSolverKind::Clarabel => {
            let _ = with_box;
            Err(ControllerError::SolverNotBuilt { id })
        }
    }
}

#[cfg(all(test, feature = "clarabel"))]
mod tests;
