//! The follower's QP (paper eq. 17): `min 1/2 ||q - u_nom||^2` subject to one reach-CBF
//! half-space and, optionally, the input's limit (a box, or the ball `|q| <= r`). Two solvers:
//! the exact closed form (projection) and Clarabel, built once and updated in place each tick.

pub mod active_set;
#[cfg(feature = "clarabel")]
mod clarabel_qp;
#[cfg(feature = "clarabel")]
pub mod clarabel_safe;
pub mod safe;

#[cfg(feature = "clarabel")]
pub use clarabel_qp::ClarabelQp;

use crate::cbf::HalfSpace;
use crate::ControllerError;
use swarm_types::bounds::LimitKind;
use swarm_types::config::QpSolverKind;
#[allow(unused_imports)]
use swarm_types::float::*;
use swarm_types::messages::QpStatus;
use swarm_types::{InputBox, InputLimit, Vector};

/// One QP instance. The caller guarantees it is feasible (see [`is_feasible`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct QpProblem<const D: usize> {
    pub nominal: Vector<D>,
    pub constraint: HalfSpace<D>,
    pub bounds: Option<InputLimit<D>>,
}

/// A solver's answer. Unless `status` is [`QpStatus::Optimal`] the input is the best point the
/// solver has, and the caller decides what to do with it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct QpSolution<const D: usize> {
    pub input: Vector<D>,
    pub status: QpStatus,
}

impl<const D: usize> QpSolution<D> {
    /// Whether the solver reported an optimum.
    pub fn converged(&self) -> bool {
        self.status == QpStatus::Optimal
    }
}

/// Computes the minimiser of a [`QpProblem`].
pub trait QpSolver<const D: usize> {
    fn solve(&mut self, problem: &QpProblem<D>) -> QpSolution<D>;
}

/// Whether some input in the bounds satisfies the half-space.
pub fn is_feasible<const D: usize>(
    constraint: &HalfSpace<D>,
    bounds: Option<&InputLimit<D>>,
) -> bool {
    match bounds {
        None => constraint.normal.norm() > 0.0 || constraint.offset <= 0.0,
        Some(b) => {
            let best = best_in_bounds(constraint, b, Vector::<D>::zeros());
            constraint.normal.dot(&best) >= constraint.offset
        }
    }
}

/// The input in the bounds that does most for the half-space (their support point along its
/// normal), nearest `nominal` where several do.
pub fn best_in_bounds<const D: usize>(
    constraint: &HalfSpace<D>,
    bounds: &InputLimit<D>,
    nominal: Vector<D>,
) -> Vector<D> {
    bounds.support(constraint.normal, nominal)
}

/// Most components an input has (in space).
const MAX_COMPONENTS: usize = 3;

/// The exact minimiser, in closed form for each shape of bounds (see [`in_box`] and
/// [`in_ball`]). Without bounds this is the projection
/// `u_nom + max(0, c - a.u_nom) / |a|^2 a`.
#[derive(Clone, Copy, Debug, Default)]
pub struct ProjectionSolver;

impl<const D: usize> QpSolver<D> for ProjectionSolver {
    fn solve(&mut self, p: &QpProblem<D>) -> QpSolution<D> {
        match &p.bounds {
            None => in_box(p.nominal, &p.constraint, None),
            Some(InputLimit::Box(b)) => in_box(p.nominal, &p.constraint, Some(b)),
            Some(InputLimit::Norm { radius }) => in_ball(p.nominal, &p.constraint, *radius),
            Some(limit @ InputLimit::Thrust(_)) => in_convex_set(p.nominal, &p.constraint, limit),
        }
    }
}

fn optimal<const D: usize>(input: Vector<D>) -> QpSolution<D> {
    QpSolution {
        input,
        status: QpStatus::Optimal,
    }
}

/// The minimiser with box bounds (or none). The KKT conditions give `q(l) = clip(u_nom + l a)`
/// for the multiplier `l >= 0` of the half-space `a . q >= c`; `phi(l) = a . q(l)` is
/// continuous, piecewise linear and non-decreasing, so `l` is found exactly between its
/// breakpoints.
pub fn in_box<const D: usize>(
    nominal: Vector<D>,
    constraint: &HalfSpace<D>,
    bounds: Option<&InputBox<D>>,
) -> QpSolution<D> {
    let a = constraint.normal;
    let c = constraint.offset;
    let clip = |q: Vector<D>| bounds.map_or(q, |b| b.clamp(q));
    let at = |l: f64| clip(nominal + a * l);
    let phi = |l: f64| a.dot(&at(l));
    if phi(0.0) >= c {
        return optimal(at(0.0));
    }
    // Breakpoints: where a component of u_nom + l a reaches a bound (at most 2 per component).
    let mut breaks = [f64::INFINITY; 2 * MAX_COMPONENTS];
    if let Some(b) = bounds {
        for k in 0..D {
            if a[k] != 0.0 {
                breaks[2 * k] = (b.lower[k] - nominal[k]) / a[k];
                breaks[2 * k + 1] = (b.upper[k] - nominal[k]) / a[k];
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
            return optimal(at(l));
        }
        left = right;
    }
    // Past the last breakpoint phi grows with the slope of the free components.
    let slope: f64 = (0..D)
        .filter(|&k| {
            let q = at(left + 1.0)[k];
            bounds.is_none_or(|b| q > b.lower[k] && q < b.upper[k])
        })
        .map(|k| a[k] * a[k])
        .sum();
    if slope > 0.0 {
        let l = left + (c - phi(left)) / slope;
        return optimal(at(l));
    }
    QpSolution {
        input: at(left),
        status: QpStatus::NotConverged,
    }
}

/// The minimiser in the ball `|q| <= r`. The problem is convex, so the first of these that is
/// feasible is the optimum: the ball's nearest point to `u_nom` (the half-space inactive); the
/// half-space's projection of `u_nom` (the ball inactive); else both bind, and the answer is
/// the point of the sphere's section by the plane `a . q = c` nearest to that projection
/// (on the plane, `|q - u_nom|^2` is `|q - q_plane|^2` plus a constant).
pub fn in_ball<const D: usize>(
    nominal: Vector<D>,
    constraint: &HalfSpace<D>,
    r: f64,
) -> QpSolution<D> {
    let (a, c) = (constraint.normal, constraint.offset);
    let on_ball = InputLimit::Norm { radius: r }.clamp(nominal);
    if a.dot(&on_ball) >= c {
        return optimal(on_ball);
    }
    let aa = a.dot(&a);
    let on_plane = nominal + a * ((c - a.dot(&nominal)) / aa);
    if on_plane.norm() <= r {
        return optimal(on_plane);
    }
    let centre = a * (c / aa);
    let radius_sq = r * r - centre.norm_squared();
    let away = on_plane - centre;
    let length = away.norm();
    if radius_sq < -r * r * 1e-12 || length == 0.0 || !length.is_finite() {
        // No point of the ball meets the half-space (the caller checks feasibility first).
        return QpSolution {
            input: on_ball,
            status: QpStatus::NotConverged,
        };
    }
    optimal(centre + away * (radius_sq.max(0.0).sqrt() / length))
}

/// Bisection steps on the multiplier; each halves its bracket, so 200 reach round-off from
/// any bracket a double holds.
const MULTIPLIER_STEPS: usize = 200;

/// The minimiser in a convex limit with a closed-form projection (a quadrotor's thrust set),
/// by the same KKT reading as [`in_box`]: `q(l) = P(u_nom + l a)` for the half-space's
/// multiplier `l >= 0`, and `phi(l) = a . q(l)` is continuous and non-decreasing (a projection
/// onto a convex set is monotone). `l` is found by bisection on that one variable, to
/// round-off: deterministic, allocation-free, at most `MULTIPLIER_STEPS` (200) projections after
/// the bracket is found. The caller has checked feasibility; if the constraint's bound is the
/// limit's very edge (`phi` reaches `c` only as `l` grows without end) the support point is the
/// answer.
pub fn in_convex_set<const D: usize>(
    nominal: Vector<D>,
    constraint: &HalfSpace<D>,
    limit: &InputLimit<D>,
) -> QpSolution<D> {
    let (a, c) = (constraint.normal, constraint.offset);
    let at = |l: f64| limit.clamp(nominal + a * l);
    let phi = |l: f64| a.dot(&at(l));
    if phi(0.0) >= c {
        return optimal(at(0.0));
    }
    let (mut low, mut high) = (0.0, 1.0 / a.norm_squared().max(f64::MIN_POSITIVE));
    while phi(high) < c {
        low = high;
        high *= 2.0;
        if !high.is_finite() || high > 1e300 {
            return optimal(limit.support(a, nominal));
        }
    }
    for _ in 0..MULTIPLIER_STEPS {
        let mid = 0.5 * (low + high);
        if mid <= low || mid >= high {
            break;
        }
        if phi(mid) >= c {
            high = mid;
        } else {
            low = mid;
        }
    }
    optimal(at(high))
}

/// The solver a follower runs: an enum rather than a boxed trait object, so a controller
/// without the heap holds one.
pub enum FollowerQp<const D: usize> {
    Projection(ProjectionSolver),
    #[cfg(feature = "clarabel")]
    Clarabel(alloc::boxed::Box<ClarabelQp<D>>),
}

impl<const D: usize> QpSolver<D> for FollowerQp<D> {
    fn solve(&mut self, problem: &QpProblem<D>) -> QpSolution<D> {
        match self {
            FollowerQp::Projection(s) => s.solve(problem),
            #[cfg(feature = "clarabel")]
            FollowerQp::Clarabel(s) => s.solve(problem),
        }
    }
}

/// The solver a scenario asks for, built for agent `id`'s problems with bounds of `shape`
/// (or none).
pub fn solver_for<const D: usize>(
    kind: QpSolverKind,
    shape: Option<LimitKind>,
    id: u32,
) -> Result<FollowerQp<D>, ControllerError> {
    match kind {
        QpSolverKind::Projection => Ok(FollowerQp::Projection(ProjectionSolver)),
        #[cfg(feature = "clarabel")]
        QpSolverKind::Clarabel => ClarabelQp::new(shape)
            .map(|s| FollowerQp::Clarabel(alloc::boxed::Box::new(s)))
            .map_err(|source| ControllerError::Solver { id, source }),
        #[cfg(not(feature = "clarabel"))]
        QpSolverKind::Clarabel => {
            let _ = shape;
            Err(ControllerError::SolverNotBuilt { id })
        }
    }
}

#[cfg(all(test, feature = "clarabel"))]
mod tests;
