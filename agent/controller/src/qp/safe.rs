//! The follower's QP with safety constraints: `min 1/2 |q - u_nom|^2 + w s + 1/2 s^2` subject to
//! the safety barriers' half-spaces (hard), the reach-CBF's half-space softened by the slack
//! `s >= 0` (`a . q + s >= c`), and the input's limit. The slack's cost is an exact penalty:
//! where the hard problem (every half-space hard) is feasible with a reach multiplier below
//! `w`, its minimiser is this one's with `s = 0`, so the reach-CBF is relaxed only where it
//! conflicts with safety and the limit (or would cost more than `w` to keep); the quadratic
//! term keeps the problem strictly convex.
//!
//! Solved exactly: the polyhedral part by the active-set method of [`super::active_set`] in the
//! scaled variables `y = (sqrt(1 + mu) q, s)`; a box is six more half-spaces; the ball
//! `|q| <= r` by the multiplier `mu` of `|q|^2 <= r^2`, the root of the monotone `|q(mu)| = r`
//! (the dual's derivative), each `q(mu)` an exact polyhedral solve.

use super::active_set::{Nearest, Point, Polyhedron, MAX_VARS};
use crate::cbf::HalfSpace;
use crate::ControllerError;
use swarm_types::config::QpSolverKind;
#[allow(unused_imports)]
use swarm_types::float::*;
use swarm_types::messages::QpStatus;
use swarm_types::{InputLimit, Vector};

/// Safety half-spaces a problem holds at most (neighbours and obstacles in range).
pub const MAX_SAFETY: usize = 40;

/// The reach-CBF's slack weight (per m/s^2 of relaxation) when a scenario sets none: far above
/// any multiplier the paper's QP reaches (the nominal input's distance to the half-space, a
/// few m/s^2), so a feasible reach constraint is never relaxed.
pub const DEFAULT_RELAXATION_WEIGHT: f64 = 1.0e3;

/// Steps on the ball's multiplier at most (each at least halves its bracket when the secant
/// stalls).
const MULTIPLIER_STEPS: usize = 200;

/// One instance.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SafeProblem<const D: usize> {
    pub nominal: Vector<D>,
    /// The paper's reach-CBF half-space, if one is due this tick.
    pub reach: Option<HalfSpace<D>>,
    /// `w`, the slack's linear cost.
    pub relaxation_weight: f64,
    /// The hard half-spaces, the first `safety_len` of them.
    pub safety: [HalfSpace<D>; MAX_SAFETY],
    pub safety_len: usize,
    pub limit: Option<InputLimit<D>>,
    /// The safety half-spaces share the slack and the reach half-space is left out: the
    /// problem of the input that falls least short of every barrier (the largest shortfall,
    /// at the cost `w s + s^2 / 2`), for when no input meets them all.
    pub soft_safety: bool,
}

/// A solve's answer.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SafeSolution<const D: usize> {
    pub input: Vector<D>,
    /// How much of the reach-CBF half-space was given up (`s`, 0 when it holds).
    pub relaxation: f64,
    /// `Optimal`; `InfeasibleInBounds` when no input in the limit meets the safety half-spaces
    /// (the input is then the nominal one, for the caller's fallback); `NotConverged` at a step
    /// limit; `DataRejected` for a limit this solver does not take (the thrust set).
    pub status: QpStatus,
}

impl<const D: usize> SafeProblem<D> {
    /// No safety half-space, no reach half-space.
    pub fn new(nominal: Vector<D>, limit: Option<InputLimit<D>>) -> SafeProblem<D> {
        SafeProblem {
            nominal,
            reach: None,
            relaxation_weight: DEFAULT_RELAXATION_WEIGHT,
            safety: [HalfSpace {
                normal: Vector::<D>::zeros(),
                offset: 0.0,
            }; MAX_SAFETY],
            safety_len: 0,
            limit,
            soft_safety: false,
        }
    }

    /// Adds a hard half-space; false when the problem holds [`MAX_SAFETY`] already.
    pub fn push_safety(&mut self, h: HalfSpace<D>) -> bool {
        if self.safety_len == MAX_SAFETY {
            return false;
        }
        self.safety[self.safety_len] = h;
        self.safety_len += 1;
        true
    }

    /// The polyhedron in `y = (sqrt(1 + mu) q, s)` and the target `(u_nom / sqrt(1 + mu), -w)`.
    fn scaled(&self, mu: f64) -> (Polyhedron, Point) {
        let scale = 1.0 / (1.0 + mu).sqrt();
        let slack = D;
        let mut poly = Polyhedron::new(D + 1);
        let mut row = |normal: &Vector<D>, slack_coefficient: f64, offset: f64| {
            let mut n = [0.0; MAX_VARS];
            for k in 0..D {
                n[k] = normal[k] * scale;
            }
            n[slack] = slack_coefficient;
            poly.push(n, offset);
        };
        let shared = if self.soft_safety { 1.0 } else { 0.0 };
        for h in &self.safety[..self.safety_len] {
            row(&h.normal, shared, h.offset);
        }
        if let Some(h) = self.reach.as_ref().filter(|_| !self.soft_safety) {
            row(&h.normal, 1.0, h.offset);
        }
        if let Some(InputLimit::Box(b)) = &self.limit {
            for k in 0..D {
                let axis = Vector::<D>::from_fn(|i, _| if i == k { 1.0 } else { 0.0 });
                if b.lower[k].is_finite() {
                    row(&axis, 0.0, b.lower[k]);
                }
                if b.upper[k].is_finite() {
                    row(&-axis, 0.0, -b.upper[k]);
                }
            }
        }
        let mut sign = [0.0; MAX_VARS];
        sign[slack] = 1.0;
        poly.push(sign, 0.0);
        let mut target = [0.0; MAX_VARS];
        for (t, n) in target.iter_mut().zip(self.nominal.iter()) {
            *t = n * scale;
        }
        target[slack] = -self.relaxation_weight;
        (poly, target)
    }

    /// The minimiser for the ball's multiplier `mu` (0 without a ball).
    fn solve_at(&self, mu: f64) -> SafeSolution<D> {
        let (poly, target) = self.scaled(mu);
        let scale = 1.0 / (1.0 + mu).sqrt();
        let answer = |y: &Point, status| SafeSolution {
            input: Vector::<D>::from_fn(|k, _| y[k] * scale),
            relaxation: y[D].max(0.0),
            status,
        };
        match poly.nearest(&target) {
            Nearest::Found(y) => answer(&y, QpStatus::Optimal),
            Nearest::Unfinished(y) => answer(&y, QpStatus::NotConverged),
            Nearest::Empty => SafeSolution {
                input: self.nominal,
                relaxation: 0.0,
                status: QpStatus::InfeasibleInBounds,
            },
        }
    }

    /// The exact minimiser.
    pub fn solve(&self) -> SafeSolution<D> {
        match self.limit {
            None | Some(InputLimit::Box(_)) => self.solve_at(0.0),
            Some(InputLimit::Norm { radius }) => self.solve_in_ball(radius),
            Some(InputLimit::Thrust(_)) => SafeSolution {
                input: self.nominal,
                relaxation: 0.0,
                status: QpStatus::DataRejected,
            },
        }
    }

    /// With the ball `|q| <= r`: `q(mu)` of the scaled problem, `|q(mu)|` non-increasing in
    /// `mu`; the answer is `q(0)` inside the ball, else `q(mu)` on its sphere. The root of
    /// `psi(mu) = 1 / |q(mu)| - 1 / r` (linear in `mu` while the same half-spaces bind) by
    /// regula falsi with the Illinois step, kept inside a bracket that only shrinks: from the
    /// first guess (exact when no half-space binds) two or three solves in the usual case.
    fn solve_in_ball(&self, r: f64) -> SafeSolution<D> {
        let inside = |s: &SafeSolution<D>| s.input.norm() <= r;
        let psi = |s: &SafeSolution<D>| 1.0 / s.input.norm() - 1.0 / r;
        let free = self.solve_at(0.0);
        if free.status != QpStatus::Optimal || inside(&free) {
            return free;
        }
        let outside = SafeSolution {
            input: self.nominal,
            relaxation: 0.0,
            status: QpStatus::InfeasibleInBounds,
        };
        let (mut low, mut psi_low) = (0.0, psi(&free));
        let mut high = (free.input.norm() / r - 1.0).max(f64::MIN_POSITIVE);
        let mut at_high = self.solve_at(high);
        while !inside(&at_high) {
            if at_high.status != QpStatus::Optimal || high > 1e300 {
                // Even the polyhedron's point nearest the origin is outside the ball.
                return outside;
            }
            (low, psi_low) = (high, psi(&at_high));
            high *= 2.0;
            at_high = self.solve_at(high);
        }
        // `psi` at each end as the secant counts it: the Illinois step halves the value of an
        // end that stays while the other moves twice in a row.
        let mut psi_high = psi(&at_high);
        let mut last_moved_high: Option<bool> = None;
        for _ in 0..MULTIPLIER_STEPS {
            // On the sphere to round-off.
            if psi(&at_high) * r <= 4.0 * f64::EPSILON {
                break;
            }
            let secant = low + (high - low) * (-psi_low) / (psi_high - psi_low);
            let mid = if secant > low && secant < high {
                secant
            } else {
                0.5 * (low + high)
            };
            if mid <= low || mid >= high {
                break;
            }
            let at_mid = self.solve_at(mid);
            let moved_high = inside(&at_mid);
            if moved_high {
                (high, psi_high, at_high) = (mid, psi(&at_mid), at_mid);
            } else {
                (low, psi_low) = (mid, psi(&at_mid));
            }
            if last_moved_high == Some(moved_high) {
                if moved_high {
                    psi_low *= 0.5;
                } else {
                    psi_high *= 0.5;
                }
            }
            last_moved_high = Some(moved_high);
        }
        at_high
    }
}

/// The solver of a robot's safety QP: the exact one, or Clarabel; an enum so a controller
/// without the heap holds one.
pub enum SafeQp<const D: usize> {
    Exact,
    /// The exact solver, a quadrotor's thrust set (which it does not take) replaced by the ball
    /// of accelerations the set delivers in every direction from hover: inside the set, so
    /// every answer is admissible, and all the barriers' braking needs.
    ExactInBall {
        radius: f64,
    },
    #[cfg(feature = "clarabel")]
    Clarabel(alloc::boxed::Box<super::clarabel_safe::ClarabelSafeQp<D>>),
}

impl<const D: usize> SafeQp<D> {
    /// The solver for agent `id`'s problems under `limit`, of the kind the scenario asks for.
    pub fn new(
        kind: QpSolverKind,
        limit: Option<InputLimit<D>>,
        id: u32,
    ) -> Result<SafeQp<D>, ControllerError> {
        match (kind, limit) {
            (QpSolverKind::Projection, Some(InputLimit::Thrust(t))) => Ok(SafeQp::ExactInBall {
                radius: t.reach_from_hover(),
            }),
            (QpSolverKind::Projection, _) => Ok(SafeQp::Exact),
            #[cfg(feature = "clarabel")]
            (QpSolverKind::Clarabel, _) => super::clarabel_safe::ClarabelSafeQp::new(limit)
                .map(|s| SafeQp::Clarabel(alloc::boxed::Box::new(s)))
                .map_err(|source| ControllerError::Solver { id, source }),
            #[cfg(not(feature = "clarabel"))]
            (QpSolverKind::Clarabel, _) => Err(ControllerError::SolverNotBuilt { id }),
        }
    }

    pub fn solve(&mut self, p: &SafeProblem<D>) -> SafeSolution<D> {
        match self {
            SafeQp::Exact => p.solve(),
            SafeQp::ExactInBall { radius } => SafeProblem {
                limit: Some(InputLimit::Norm { radius: *radius }),
                ..*p
            }
            .solve(),
            #[cfg(feature = "clarabel")]
            SafeQp::Clarabel(s) => s.solve(p),
        }
    }
}

#[cfg(all(test, feature = "clarabel"))]
mod tests;
