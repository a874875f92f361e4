//! The nominal (backstepping) law of the paper's Theorem 3, given with its QP, eq. (17):
//!
//! `u_iv = h^-1 ( -f - K1 xi_p + K1 (v_T - v_i) + K2 xi_v )`, with `xi_p = p_T`,
//! `xi_v = v_T - v_i + K1 xi_p`, `K1 = kappa1 I`, `K2 = kappa2 I` and `f = 0` for both models.
//!
//! Backstepping: `xi_v` is the velocity error of the virtual control `v_T + K1 p_T`, and the law
//! makes the error dynamics `xi_p' = -K1 xi_p + xi_v`, `xi_v' = K1 xi_p - K2 xi_v` (for a target
//! moving at constant velocity), exponentially stable when `kappa1 > 1`, `kappa2 > 1 + kappa1/2`.

use crate::space::{Euclidean, Space};
use nalgebra::SMatrix;
use swarm_types::config::Gains;
#[allow(unused_imports)]
use swarm_types::float::*;
use swarm_types::Vector;

/// `u_iv` of eq. (17) for the target `target` (`p_T`, own frame) moving at `target_velocity`,
/// own velocity `velocity` and the input map `h`.
pub fn backstepping_eq17<const D: usize>(
    target: Vector<D>,
    target_velocity: Vector<D>,
    velocity: Vector<D>,
    gains: &Gains,
    h: &SMatrix<f64, D, D>,
) -> Vector<D>
where
    Euclidean: Space<D>,
{
    let (k1, k2) = (gains.kappa1, gains.kappa2);
    let xi_v = target_velocity - velocity + target * k1;
    let accel = -target * k1 + (target_velocity - velocity) * k1 + xi_v * k2;
    Euclidean::inverse_input_map(h) * accel
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::input_map::input_map;
    use nalgebra::Matrix2;
    use swarm_types::config::DynamicsKind;
    use swarm_types::Vec2;

    const GAINS: Gains = Gains {
        kappa1: 1.5,
        kappa2: 2.5,
    };

    /// For a double integrator (`h = I`), the law gives exactly the paper's error dynamics
    /// `xi_v' = K1 xi_p - K2 xi_v`, with `xi_v' = K1 (v_T - v) - u` for a constant `v_T`.
    #[test]
    fn double_integrator_error_dynamics_are_those_of_the_proof() {
        let (p_t, v_t, v) = (
            Vec2::new(0.4, -0.3),
            Vec2::new(0.25, 0.0),
            Vec2::new(0.1, 0.2),
        );
        let u = backstepping_eq17(p_t, v_t, v, &GAINS, &Matrix2::identity());
        let xi_p = p_t;
        let xi_v = v_t - v + xi_p * GAINS.kappa1;
        let xi_v_rate = (v_t - v) * GAINS.kappa1 - u;
        let expected = xi_p * GAINS.kappa1 - xi_v * GAINS.kappa2;
        assert!(
            (xi_v_rate - expected).norm() < 1e-15,
            "{xi_v_rate} vs {expected}"
        );
    }

    /// For a differential drive the law asks the same acceleration through `h(v)`.
    #[test]
    fn differential_drive_gets_the_same_acceleration_through_its_input_map() {
        let (p_t, v_t, v) = (
            Vec2::new(-0.2, 0.7),
            Vec2::new(0.25, 0.0),
            Vec2::new(0.3, 0.1),
        );
        let h = input_map(DynamicsKind::DifferentialDrive, 0.3, 0.5, 0.01);
        let through_h = h * backstepping_eq17(p_t, v_t, v, &GAINS, &h);
        let direct = backstepping_eq17(p_t, v_t, v, &GAINS, &Matrix2::identity());
        assert!((through_h - direct).norm() < 1e-12);
        // At the target with the target's velocity there is nothing to correct.
        let rest = backstepping_eq17(Vec2::zeros(), v_t, v_t, &GAINS, &h);
        assert!(rest.norm() < 1e-15);
    }
}
