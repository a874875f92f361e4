//! Box bounds on a robot's input `u`, one type for both sides: the controller clamps into them
//! and the physics process admits or rejects a command by them.

use crate::geometry::Vec2;
use crate::parameters::{DynamicsKind, InputBounds};

/// Relative slack when admitting a command: a bound met with equality by a QP solver may come
/// out a few ulps over.
const ADMIT_RELATIVE: f64 = 1e-9;
/// Absolute slack for bounds near zero.
const ADMIT_ABSOLUTE: f64 = 1e-12;

/// Component-wise `lower <= u <= upper`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct InputBox {
    pub lower: Vec2,
    pub upper: Vec2,
}

impl InputBox {
    /// The bounds that apply to `dynamics`, if the scenario sets any: `|u_x|, |u_y| <= max_accel`
    /// for a double integrator, `|a| <= max_accel` and `|omega| <= max_turn_rate` for a
    /// differential drive.
    pub fn for_dynamics(bounds: &InputBounds, dynamics: DynamicsKind) -> Option<InputBox> {
        let symmetric = |x: f64, y: f64| InputBox {
            lower: Vec2::new(-x, -y),
            upper: Vec2::new(x, y),
        };
        match dynamics {
            DynamicsKind::DoubleIntegrator => bounds
                .double_integrator
                .map(|b| symmetric(b.max_accel, b.max_accel)),
            DynamicsKind::DifferentialDrive => bounds
                .differential_drive
                .map(|b| symmetric(b.max_accel, b.max_turn_rate)),
        }
    }

    /// The nearest input inside the box.
    pub fn clamp(&self, u: Vec2) -> Vec2 {
        Vec2::new(
            u.x.clamp(self.lower.x, self.upper.x),
            u.y.clamp(self.lower.y, self.upper.y),
        )
    }

    /// Whether `u` is inside the box, up to the round-off a solver leaves on an active bound.
    /// NaN is never admitted.
    pub fn admits(&self, u: Vec2) -> bool {
        let slack = |b: f64| b.abs() * ADMIT_RELATIVE + ADMIT_ABSOLUTE;
        (0..2).all(|k| {
            u[k] >= self.lower[k] - slack(self.lower[k])
                && u[k] <= self.upper[k] + slack(self.upper[k])
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::parameters::{DifferentialDriveBounds, DoubleIntegratorBounds};

    #[test]
    fn bounds_follow_the_dynamics_and_admit_round_off_on_the_bound_only() {
        let bounds = InputBounds {
            double_integrator: Some(DoubleIntegratorBounds { max_accel: 2.0 }),
            differential_drive: Some(DifferentialDriveBounds {
                max_accel: 1.0,
                max_turn_rate: 3.0,
            }),
        };
        let dd = InputBox::for_dynamics(&bounds, DynamicsKind::DifferentialDrive).unwrap();
        assert_eq!(dd.clamp(Vec2::new(-6.0, 4.0)), Vec2::new(-1.0, 3.0));
        assert!(dd.admits(Vec2::new(1.0 + 1e-15, -3.0)));
        assert!(!dd.admits(Vec2::new(1.01, 0.0)));
        assert!(!dd.admits(Vec2::new(f64::NAN, 0.0)));
        let di = InputBox::for_dynamics(&bounds, DynamicsKind::DoubleIntegrator).unwrap();
        assert!(!di.admits(Vec2::new(0.0, -2.5)));
        assert!(
            InputBox::for_dynamics(&InputBounds::default(), DynamicsKind::DoubleIntegrator)
                .is_none()
        );
    }
}
