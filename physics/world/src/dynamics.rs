//! True dynamics of each robot, integrated with classic RK4 over one step with the input and
//! the disturbance held constant (zero-order hold), as a sampled controller applies them.
//! Bodies live in space; a differential drive moves in the plane of its start (`z` constant).

use swarm_model::scenario::DynamicsKind;
use swarm_model::Vec3;

/// The physical state of one robot.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum BodyState {
    /// `p' = v + d`, `v' = u`.
    DoubleIntegrator { position: Vec3, velocity: Vec3 },
    /// `p' = beta (cos delta, sin delta) + d`, `beta' = a`, `delta' = omega`, `u = (a, omega)`.
    DifferentialDrive {
        position: Vec3,
        speed: f64,
        heading: f64,
    },
}

impl BodyState {
    /// A body at rest in its model's coordinates, moving with `velocity`.
    pub fn new(kind: DynamicsKind, position: Vec3, velocity: Vec3) -> BodyState {
        match kind {
            // A quadrotor is a point mass moved by its commanded acceleration, as a double
            // integrator is; what differs is the thrust its command may ask (its input limit).
            DynamicsKind::DoubleIntegrator | DynamicsKind::Quadrotor => {
                BodyState::DoubleIntegrator { position, velocity }
            }
            DynamicsKind::DifferentialDrive => BodyState::DifferentialDrive {
                position,
                speed: velocity.norm(),
                heading: velocity.y.atan2(velocity.x),
            },
        }
    }

    pub fn position(&self) -> Vec3 {
        match *self {
            BodyState::DoubleIntegrator { position, .. } => position,
            BodyState::DifferentialDrive { position, .. } => position,
        }
    }

    /// Velocity from the robot's own state (what its odometry reports; the disturbance is
    /// an external drift it does not sense).
    pub fn velocity(&self) -> Vec3 {
        match *self {
            BodyState::DoubleIntegrator { velocity, .. } => velocity,
            BodyState::DifferentialDrive { speed, heading, .. } => {
                Vec3::new(heading.cos(), heading.sin(), 0.0) * speed
            }
        }
    }

    /// Orientation of a differential drive; direction of motion of a double integrator.
    pub fn heading(&self) -> f64 {
        match *self {
            BodyState::DoubleIntegrator { velocity, .. } => velocity.y.atan2(velocity.x),
            BodyState::DifferentialDrive { heading, .. } => heading,
        }
    }

    /// Signed forward speed of a differential drive; `|v|` of a double integrator.
    pub fn speed(&self) -> f64 {
        match *self {
            BodyState::DoubleIntegrator { velocity, .. } => velocity.norm(),
            BodyState::DifferentialDrive { speed, .. } => speed,
        }
    }

    /// The state after `dt` under constant `input` and `disturbance` (RK4).
    pub fn step(&self, input: Vec3, disturbance: Vec3, dt: f64) -> BodyState {
        match *self {
            BodyState::DoubleIntegrator { position, velocity } => {
                // Exact for a constant input; written as RK4 of (p, v) it reduces to this.
                BodyState::DoubleIntegrator {
                    position: position + (velocity + disturbance) * dt + input * (0.5 * dt * dt),
                    velocity: velocity + input * dt,
                }
            }
            BodyState::DifferentialDrive {
                position,
                speed,
                heading,
            } => {
                let (a, omega) = (input.x, input.y);
                let rate = |beta: f64, delta: f64| {
                    Vec3::new(delta.cos(), delta.sin(), 0.0) * beta + disturbance
                };
                // beta and delta are linear in time under a constant input: evaluate them exactly
                // at the RK4 stages; the position is the only state RK4 really integrates.
                let k1 = rate(speed, heading);
                let k2 = rate(speed + a * dt / 2.0, heading + omega * dt / 2.0);
                let k4 = rate(speed + a * dt, heading + omega * dt);
                BodyState::DifferentialDrive {
                    position: position + (k1 + k2 * 4.0 + k4) * (dt / 6.0),
                    speed: speed + a * dt,
                    heading: heading + omega * dt,
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn double_integrator_is_exact_under_constant_input() {
        let mut s = BodyState::new(
            DynamicsKind::DoubleIntegrator,
            Vec3::new(1.0, -1.0, 0.0),
            Vec3::new(0.2, 0.1, 0.0),
        );
        let (u, d, dt) = (Vec3::new(-0.3, 0.5, 0.0), Vec3::new(0.05, 0.0, 0.0), 0.01);
        for _ in 0..1000 {
            s = s.step(u, d, dt);
        }
        let t = 10.0;
        let p = Vec3::new(1.0, -1.0, 0.0) + (Vec3::new(0.2, 0.1, 0.0) + d) * t + u * (0.5 * t * t);
        assert!((s.position() - p).norm() < 1e-10);
        assert!((s.velocity() - (Vec3::new(0.2, 0.1, 0.0) + u * t)).norm() < 1e-12);
    }

    #[test]
    fn differential_drive_turning_at_constant_speed_follows_the_circle() {
        let (v, omega) = (0.5, 0.8);
        let mut s = BodyState::new(
            DynamicsKind::DifferentialDrive,
            Vec3::zeros(),
            Vec3::new(v, 0.0, 0.0),
        );
        let dt = 0.01;
        for _ in 0..1000 {
            s = s.step(Vec3::new(0.0, omega, 0.0), Vec3::zeros(), dt);
        }
        let t = 10.0;
        let r = v / omega;
        let exact = Vec3::new(r * (omega * t).sin(), r * (1.0 - (omega * t).cos()), 0.0);
        assert!(
            (s.position() - exact).norm() < 1e-9,
            "{}",
            (s.position() - exact).norm()
        );
        assert!((s.heading() - omega * t).abs() < 1e-12);
    }

    #[test]
    fn differential_drive_accelerating_straight_is_exact() {
        let mut s = BodyState::new(
            DynamicsKind::DifferentialDrive,
            Vec3::zeros(),
            Vec3::new(0.0, 0.3, 0.0),
        );
        for _ in 0..500 {
            s = s.step(Vec3::new(0.2, 0.0, 0.0), Vec3::zeros(), 0.01);
        }
        let t = 5.0;
        assert!((s.position() - Vec3::new(0.0, 0.3 * t + 0.1 * t * t, 0.0)).norm() < 1e-12);
        assert!((s.speed() - (0.3 + 0.2 * t)).abs() < 1e-12);
    }

    #[test]
    fn differential_drive_converges_at_fourth_order() {
        // Accelerating while turning (a Fresnel-type curve): halving dt cuts the error ~16x.
        let run = |steps: usize| {
            let mut s = BodyState::new(
                DynamicsKind::DifferentialDrive,
                Vec3::zeros(),
                Vec3::new(0.4, 0.0, 0.0),
            );
            let dt = 4.0 / steps as f64;
            for _ in 0..steps {
                s = s.step(Vec3::new(0.3, 1.1, 0.0), Vec3::zeros(), dt);
            }
            s.position()
        };
        let reference = run(64_000);
        let (e1, e2) = ((run(100) - reference).norm(), (run(200) - reference).norm());
        let order = (e1 / e2).log2();
        assert!((3.7..4.3).contains(&order), "observed order {order}");
    }
}
