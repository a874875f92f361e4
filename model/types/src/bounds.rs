//! Bounds on a robot's input `u`, one type for both sides: the controller keeps its input in
//! them and the physics process admits or rejects a command by them.

#[allow(unused_imports)]
use crate::float::*;
use crate::geometry::{resized, Vector};
use crate::parameters::{BoundShape, DynamicsKind, InputBounds};

mod thrust;
pub use thrust::ThrustLimit;

/// Relative slack when admitting a command: a bound met with equality by a QP solver may come
/// out a few ulps over.
const ADMIT_RELATIVE: f64 = 1e-9;
/// Absolute slack for bounds near zero.
const ADMIT_ABSOLUTE: f64 = 1e-12;

/// A direction's component below this share of its largest is taken as zero by
/// [`InputBox::support`].
const TIE: f64 = 1e-9;

fn slack(bound: f64) -> f64 {
    bound.abs() * ADMIT_RELATIVE + ADMIT_ABSOLUTE
}

/// Component-wise `lower <= u <= upper`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct InputBox<const D: usize> {
    pub lower: Vector<D>,
    pub upper: Vector<D>,
}

impl<const D: usize> InputBox<D> {
    /// `|u_k| <= limit_k`.
    pub fn symmetric(limit: Vector<D>) -> InputBox<D> {
        InputBox {
            lower: -limit,
            upper: limit,
        }
    }

    /// The nearest input inside the box.
    pub fn clamp(&self, u: Vector<D>) -> Vector<D> {
        Vector::<D>::from_fn(|k, _| u[k].clamp(self.lower[k], self.upper[k]))
    }

    /// Whether `u` is inside the box, up to the round-off a solver leaves on an active bound.
    /// NaN is never admitted.
    pub fn admits(&self, u: Vector<D>) -> bool {
        self.within(u, slack)
    }

    /// Whether `u` is inside the box, up to `slack` of each bound.
    fn within(&self, u: Vector<D>, slack: impl Fn(f64) -> f64) -> bool {
        (0..D).all(|k| {
            u[k] >= self.lower[k] - slack(self.lower[k])
                && u[k] <= self.upper[k] + slack(self.upper[k])
        })
    }

    /// The point that goes furthest along `direction` (the box's support point) and, along
    /// an axis the direction does not favour, the one nearest `near`. An axis counts as not
    /// favoured below [`TIE`] of the direction's largest component: a direction computed with
    /// exact zeros and the same one turned and back (zeros become round-off) then pick the
    /// same point, where the sign of the round-off would pick opposite corners.
    pub fn support(&self, direction: Vector<D>, near: Vector<D>) -> Vector<D> {
        let tie = TIE * direction.amax();
        let pick = |k: usize| {
            let n = direction[k];
            if n > tie {
                self.upper[k]
            } else if n < -tie {
                self.lower[k]
            } else {
                near[k].clamp(self.lower[k], self.upper[k])
            }
        };
        Vector::<D>::from_fn(|k, _| pick(k))
    }
}

/// Where an input lies with respect to its limit ([`InputLimit::fit`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Fit {
    Inside,
    Edge,
    Outside,
}

/// The kinds of [`InputLimit`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LimitKind {
    Box,
    Norm,
    Thrust,
}

/// The set a robot's input must stay in: a box per axis, a ball `|u| <= radius`, or a
/// quadrotor's thrust set (in space only: its third component is the vertical).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum InputLimit<const D: usize> {
    Box(InputBox<D>),
    Norm { radius: f64 },
    Thrust(ThrustLimit),
}

impl<const D: usize> InputLimit<D> {
    /// The limit that applies to `dynamics`, if the scenario sets one: `|u| <= max_accel` (or
    /// per axis, `shape = "box"`) for a double integrator, the box `|a| <= max_accel`,
    /// `|omega| <= max_turn_rate` for a differential drive (its inputs have different units,
    /// and both are the robot's own, so the box turns with it).
    pub fn for_dynamics(bounds: &InputBounds, dynamics: DynamicsKind) -> Option<InputLimit<D>> {
        match dynamics {
            DynamicsKind::DoubleIntegrator => bounds.double_integrator.map(|b| match b.shape {
                BoundShape::Norm => InputLimit::Norm {
                    radius: b.max_accel,
                },
                BoundShape::Box => {
                    InputLimit::Box(InputBox::symmetric(Vector::<D>::repeat(b.max_accel)))
                }
            }),
            DynamicsKind::Quadrotor => bounds
                .quadrotor
                .map(|q| InputLimit::Thrust(ThrustLimit::new(&q))),
            // Beyond (a, omega) a differential drive has no input: held at 0.
            DynamicsKind::DifferentialDrive => bounds.differential_drive.map(|b| {
                let limits = [b.max_accel, b.max_turn_rate];
                InputLimit::Box(InputBox::symmetric(Vector::<D>::from_fn(|k, _| {
                    limits.get(k).copied().unwrap_or(0.0)
                })))
            }),
        }
    }

    /// The largest `|u|` inside the limit.
    pub fn largest_norm(&self) -> f64 {
        match self {
            InputLimit::Box(b) => {
                Vector::<D>::from_fn(|k, _| b.lower[k].abs().max(b.upper[k].abs())).norm()
            }
            InputLimit::Norm { radius } => *radius,
            // |u| = |w - g e_z| <= |w| + g.
            InputLimit::Thrust(t) => t.max_accel + t.gravity,
        }
    }

    /// The nearest input inside the limit.
    pub fn clamp(&self, u: Vector<D>) -> Vector<D> {
        match self {
            InputLimit::Box(b) => b.clamp(u),
            InputLimit::Norm { radius } => {
                let norm = u.norm();
                if norm > *radius {
                    u * (*radius / norm)
                } else {
                    u
                }
            }
            InputLimit::Thrust(t) => resized(&t.clamp(resized(&u))),
        }
    }

    /// Whether `u` is inside the limit, up to the round-off a solver leaves on an active
    /// bound. NaN is never admitted.
    pub fn admits(&self, u: Vector<D>) -> bool {
        self.within(u, slack)
    }

    /// Whether `u` is inside, with no slack for round-off.
    pub fn contains(&self, u: Vector<D>) -> bool {
        self.within(u, |_| 0.0)
    }

    /// Whether `u` is inside, up to `slack` of each bound.
    fn within(&self, u: Vector<D>, slack: impl Fn(f64) -> f64) -> bool {
        match self {
            InputLimit::Box(b) => b.within(u, slack),
            InputLimit::Norm { radius } => u.norm() <= radius + slack(*radius),
            InputLimit::Thrust(t) => t.admits(resized(&u), slack),
        }
    }

    /// Where `u` lies: inside, on the edge (within `edge` of it, relative: pushed outwards from
    /// zero by that share it leaves; every limit holds zero inside), or outside (beyond the
    /// round-off [`InputLimit::admits`] allows). One pass for the common case of a point well
    /// inside.
    pub fn fit(&self, u: Vector<D>, edge: f64) -> Fit {
        let (admitted, inside) = match self {
            InputLimit::Norm { radius } => {
                let norm = u.norm();
                (
                    norm <= radius + slack(*radius),
                    norm * (1.0 + edge) <= *radius,
                )
            }
            _ => (self.admits(u), self.contains(u * (1.0 + edge))),
        };
        match (admitted, inside) {
            (false, _) => Fit::Outside,
            (true, true) => Fit::Inside,
            (true, false) => Fit::Edge,
        }
    }

    /// The input in the limit that goes furthest along `direction` (its support point); where
    /// several do (a box's edge or face, any point for a zero direction), the one nearest
    /// `near`.
    pub fn support(&self, direction: Vector<D>, near: Vector<D>) -> Vector<D> {
        match self {
            InputLimit::Box(b) => b.support(direction, near),
            InputLimit::Norm { radius } => {
                let norm = direction.norm();
                if norm > 0.0 {
                    direction * (*radius / norm)
                } else {
                    self.clamp(near)
                }
            }
            InputLimit::Thrust(t) => resized(&t.support(resized(&direction), resized(&near))),
        }
    }

    /// The limit on the first `E` components (`E <= D`): what a planar controller keeps of a
    /// limit in space.
    pub fn narrow<const E: usize>(&self) -> InputLimit<E> {
        match self {
            InputLimit::Box(b) => InputLimit::Box(InputBox {
                lower: resized(&b.lower),
                upper: resized(&b.upper),
            }),
            InputLimit::Norm { radius } => InputLimit::Norm { radius: *radius },
            InputLimit::Thrust(t) => InputLimit::Thrust(*t),
        }
    }

    /// Which kind of set it is (what a solver's fixed structure must hold).
    pub fn kind(&self) -> LimitKind {
        match self {
            InputLimit::Box(_) => LimitKind::Box,
            InputLimit::Norm { .. } => LimitKind::Norm,
            InputLimit::Thrust(_) => LimitKind::Thrust,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Vec2;
    use crate::parameters::{DifferentialDriveBounds, DoubleIntegratorBounds};

    fn bounds(shape: BoundShape) -> InputBounds {
        InputBounds {
            double_integrator: Some(DoubleIntegratorBounds {
                max_accel: 2.0,
                shape,
            }),
            differential_drive: Some(DifferentialDriveBounds {
                max_accel: 1.0,
                max_turn_rate: 3.0,
            }),
            quadrotor: None,
        }
    }

    #[test]
    fn bounds_follow_the_dynamics_and_admit_round_off_on_the_bound_only() {
        let dd = InputLimit::<2>::for_dynamics(
            &bounds(BoundShape::Box),
            DynamicsKind::DifferentialDrive,
        )
        .unwrap();
        assert_eq!(dd.clamp(Vec2::new(-6.0, 4.0)), Vec2::new(-1.0, 3.0));
        assert!(dd.admits(Vec2::new(1.0 + 1e-15, -3.0)));
        assert!(!dd.admits(Vec2::new(1.01, 0.0)));
        assert!(!dd.admits(Vec2::new(f64::NAN, 0.0)));
        let di =
            InputLimit::<2>::for_dynamics(&bounds(BoundShape::Box), DynamicsKind::DoubleIntegrator)
                .unwrap();
        assert!(!di.admits(Vec2::new(0.0, -2.5)));
        assert!(di.admits(Vec2::new(1.9, -1.9)), "a box admits its corners");
        assert!(InputLimit::<2>::for_dynamics(
            &InputBounds::default(),
            DynamicsKind::DoubleIntegrator
        )
        .is_none());
    }

    #[test]
    fn a_box_support_point_takes_round_off_for_zero() {
        let b = InputBox::symmetric(Vec2::new(1.0, 3.0));
        let near = Vec2::new(0.2, -5.0);
        assert_eq!(b.support(Vec2::new(2.0, -1.0), near), Vec2::new(1.0, -3.0));
        // No preference along y: the point nearest `near` there, exact zero or round-off.
        for y in [0.0, 1e-17, -1e-17] {
            assert_eq!(b.support(Vec2::new(2.0, y), near), Vec2::new(1.0, -3.0));
        }
        let near = Vec2::new(0.2, 0.5);
        assert_eq!(
            b.support(Vec2::new(-2.0, 1e-17), near),
            Vec2::new(-1.0, 0.5)
        );
    }

    #[test]
    fn the_norm_bound_is_a_ball_in_every_direction() {
        let ball = InputLimit::<2>::for_dynamics(
            &bounds(BoundShape::Norm),
            DynamicsKind::DoubleIntegrator,
        )
        .unwrap();
        assert_eq!(ball, InputLimit::Norm { radius: 2.0 });
        assert!(!ball.admits(Vec2::new(1.9, -1.9)), "|u| = 2.69 > 2");
        assert!(ball.admits(Vec2::new(1.2, 1.6 + 1e-12)));
        assert!(!ball.admits(Vec2::new(f64::NAN, 0.0)));
        let clamped = ball.clamp(Vec2::new(3.0, 4.0));
        assert!((clamped - Vec2::new(1.2, 1.6)).norm() < 1e-15);
        assert_eq!(ball.clamp(Vec2::new(0.3, -0.4)), Vec2::new(0.3, -0.4));
        let s = ball.support(Vec2::new(0.0, -5.0), Vec2::zeros());
        assert_eq!(s, Vec2::new(0.0, -2.0));
        assert_eq!(
            ball.support(Vec2::zeros(), Vec2::new(0.5, 0.0)),
            Vec2::new(0.5, 0.0)
        );
        // A differential drive's box is in its own inputs (a, omega) whatever the shape says.
        let dd = InputLimit::<2>::for_dynamics(
            &bounds(BoundShape::Norm),
            DynamicsKind::DifferentialDrive,
        )
        .unwrap();
        assert_eq!(dd.kind(), LimitKind::Box);
    }
}
