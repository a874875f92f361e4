//! The control-affine input map `v' = f(v) + h(v) u` of each dynamics model (paper eq. 1),
//! with `f = 0` for both models here.

use nalgebra::Matrix2;
use swarm_types::config::DynamicsKind;
#[allow(unused_imports)]
use swarm_types::float::*;

/// `h(v)` at the given heading and signed speed. For a differential drive
/// `h = [[cos d, -beta sin d], [sin d, beta cos d]]`, singular at `beta = 0`: its speed is
/// kept at least `min_speed` (with its sign) so that `h` stays invertible.
pub fn input_map(dynamics: DynamicsKind, heading: f64, speed: f64, min_speed: f64) -> Matrix2<f64> {
    match dynamics {
        DynamicsKind::DoubleIntegrator | DynamicsKind::Quadrotor => Matrix2::identity(),
        DynamicsKind::DifferentialDrive => {
            let beta = if speed < 0.0 {
                speed.min(-min_speed)
            } else {
                speed.max(min_speed)
            };
            let (s, c) = heading.sin_cos();
            Matrix2::new(c, -beta * s, s, beta * c)
        }
    }
}

/// `h^-1` of [`input_map`]: closed form, never singular thanks to the speed floor.
pub fn inverse_input_map(h: &Matrix2<f64>) -> Matrix2<f64> {
    let det = h[(0, 0)] * h[(1, 1)] - h[(0, 1)] * h[(1, 0)];
    Matrix2::new(h[(1, 1)], -h[(0, 1)], -h[(1, 0)], h[(0, 0)]) / det
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn differential_drive_map_is_the_velocity_derivative() {
        // v = beta (cos d, sin d): v' = a (cos d, sin d) + beta omega (-sin d, cos d).
        let (beta, d, a, omega) = (0.7, 0.4, 0.3, -1.2);
        let h = input_map(DynamicsKind::DifferentialDrive, d, beta, 0.01);
        let vdot = h * nalgebra::Vector2::new(a, omega);
        let expected = nalgebra::Vector2::new(
            a * d.cos() - beta * omega * d.sin(),
            a * d.sin() + beta * omega * d.cos(),
        );
        assert!((vdot - expected).norm() < 1e-15);
        assert!((h.determinant() - beta).abs() < 1e-15);
        assert!((inverse_input_map(&h) * h - Matrix2::identity()).norm() < 1e-14);
    }

    #[test]
    fn speed_floor_keeps_the_map_invertible_with_sign() {
        let h = input_map(DynamicsKind::DifferentialDrive, 0.0, 0.0, 0.05);
        assert!((h.determinant() - 0.05).abs() < 1e-15);
        let h = input_map(DynamicsKind::DifferentialDrive, 0.0, -0.001, 0.05);
        assert!((h.determinant() + 0.05).abs() < 1e-15);
    }
}
