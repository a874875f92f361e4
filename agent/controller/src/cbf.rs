//! The reach-CBF of paper eq. (13)-(14): `b = <v_hat, p_T_hat> - cos(theta_k)` must grow at
//! rate `mu / tau` until the velocity points at the target within `gamma`, where
//! `theta_k` is the angle at the start `t_k` of the current interval (start, or the last
//! switch) and `mu = cos(gamma) - cos(theta_k)`.

use nalgebra::SMatrix;
#[allow(unused_imports)]
use swarm_types::float::*;
use swarm_types::messages::CbfPhase;
use swarm_types::Vector;

/// `||K_h||` below this: the single constraint cannot steer `b` (e.g. anti-alignment).
pub const DEGENERATE_GAIN: f64 = 1e-9;

/// The linear constraint `normal . q >= offset` on the input `q`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HalfSpace<const D: usize> {
    pub normal: Vector<D>,
    pub offset: f64,
}

/// What the reach-CBF asks for at one tick.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CbfDemand<const D: usize> {
    pub phase: CbfPhase,
    /// The barrier value `b` (0 while pending).
    pub barrier: f64,
    /// The constraint to enforce this tick, if any.
    pub constraint: Option<HalfSpace<D>>,
    /// The constraint was due but `||K_h|| ~ 0`: it cannot be enforced.
    pub degenerate: bool,
}

/// The reach-CBF of one follower across its intervals.
#[derive(Clone, Debug)]
pub struct ReachCbf {
    cos_gamma: f64,
    tau: f64,
    min_speed: f64,
    min_target_distance: f64,
    phase: CbfPhase,
    cos_theta_k: f64,
    mu: f64,
}

impl ReachCbf {
    pub fn new(gamma: f64, tau: f64, min_speed: f64, min_target_distance: f64) -> Self {
        ReachCbf {
            cos_gamma: gamma.cos(),
            tau,
            min_speed,
            min_target_distance,
            phase: CbfPhase::Pending,
            cos_theta_k: 1.0,
            mu: 0.0,
        }
    }

    /// Starts a new interval `Omega_k` (at the start and at every target switch).
    pub fn restart(&mut self) {
        self.phase = CbfPhase::Pending;
    }

    pub fn phase(&self) -> CbfPhase {
        self.phase
    }

    /// The constraint for this tick, from own velocity `v`, target `p_t` (own frame), target
    /// velocity `v_t` and the input map `h` (`f = 0`).
    pub fn demand<const D: usize>(
        &mut self,
        v: Vector<D>,
        p_t: Vector<D>,
        v_t: Vector<D>,
        h: &SMatrix<f64, D, D>,
    ) -> CbfDemand<D> {
        let speed = v.norm();
        let distance = p_t.norm();
        let idle = CbfDemand {
            phase: self.phase,
            barrier: 0.0,
            constraint: None,
            degenerate: false,
        };
        if !(speed >= self.min_speed && distance >= self.min_target_distance) {
            return idle; // no direction to align: wait (Pending stays Pending)
        }
        let v_hat = v / speed;
        let p_hat = p_t / distance;
        let cos_theta = v_hat.dot(&p_hat);
        if self.phase == CbfPhase::Pending {
            self.cos_theta_k = cos_theta;
            self.mu = self.cos_gamma - cos_theta;
            self.phase = if self.mu > 0.0 {
                CbfPhase::Active
            } else {
                CbfPhase::Reached
            };
        }
        let barrier = cos_theta - self.cos_theta_k;
        if self.phase == CbfPhase::Active && barrier >= self.mu {
            self.phase = CbfPhase::Reached;
        }
        if self.phase != CbfPhase::Active {
            return CbfDemand {
                phase: self.phase,
                barrier,
                ..idle
            };
        }
        let across_v = SMatrix::<f64, D, D>::identity() - v_hat * v_hat.transpose();
        let across_p = SMatrix::<f64, D, D>::identity() - p_hat * p_hat.transpose();
        // K_h^T = p_hat^T (I - v_hat v_hat^T) h / |v|;  K_f = v_hat . d/dt(p_hat).
        let k_h = h.transpose() * (across_v * p_hat) / speed;
        let p_hat_rate = across_p * (v_t - v) / distance;
        let k_f = v_hat.dot(&p_hat_rate);
        if k_h.norm() < DEGENERATE_GAIN {
            return CbfDemand {
                phase: self.phase,
                barrier,
                constraint: None,
                degenerate: true,
            };
        }
        CbfDemand {
            phase: self.phase,
            barrier,
            constraint: Some(HalfSpace {
                normal: k_h,
                offset: self.mu / self.tau - k_f,
            }),
            degenerate: false,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Matrix2;
    use swarm_types::Vec2;

    fn cbf() -> ReachCbf {
        ReachCbf::new(5f64.to_radians(), 1.0, 1e-3, 1e-3)
    }

    #[test]
    fn constraint_is_the_time_derivative_of_the_barrier() {
        // Double integrator, target fixed in the world (v_t = 0): b' must equal
        // K_f + K_h . u for any u, checked by finite differences on the true motion.
        let (mut v, mut p_t) = (Vec2::new(0.3, 0.1), Vec2::new(0.2, 0.9));
        let u = Vec2::new(-0.4, 0.7);
        let mut c = cbf();
        let d = c.demand(v, p_t, Vec2::zeros(), &Matrix2::identity());
        let hs = d.constraint.expect("misaligned: constraint active");
        let b = |v: Vec2, p: Vec2| v.normalize().dot(&p.normalize());
        let h = 1e-6;
        let b0 = b(v, p_t);
        p_t -= v * h; // target fixed: relative position shrinks by own motion
        v += u * h;
        let rate = (b(v, p_t) - b0) / h;
        let predicted = hs.normal.dot(&u) - (hs.offset - c.mu / c.tau);
        assert!((rate - predicted).abs() < 1e-5, "{rate} vs {predicted}");
    }

    #[test]
    fn phases_run_pending_active_reached_and_restart() {
        let mut c = cbf();
        let h = Matrix2::identity();
        assert_eq!(
            c.demand(Vec2::zeros(), Vec2::new(1.0, 0.0), Vec2::zeros(), &h)
                .phase,
            CbfPhase::Pending
        );
        let d = c.demand(Vec2::new(0.0, 1.0), Vec2::new(1.0, 0.0), Vec2::zeros(), &h);
        assert_eq!(d.phase, CbfPhase::Active);
        assert!(d.constraint.is_some());
        // Now aligned within gamma: reached, and it stays off.
        let d = c.demand(Vec2::new(1.0, 0.01), Vec2::new(1.0, 0.0), Vec2::zeros(), &h);
        assert_eq!(d.phase, CbfPhase::Reached);
        let d = c.demand(Vec2::new(0.0, 1.0), Vec2::new(1.0, 0.0), Vec2::zeros(), &h);
        assert!(d.constraint.is_none());
        c.restart();
        let d = c.demand(Vec2::new(0.0, 1.0), Vec2::new(1.0, 0.0), Vec2::zeros(), &h);
        assert_eq!(d.phase, CbfPhase::Active);
        // Already aligned at the start: nothing to reach.
        c.restart();
        let d = c.demand(Vec2::new(1.0, 0.0), Vec2::new(1.0, 0.0), Vec2::zeros(), &h);
        assert_eq!(d.phase, CbfPhase::Reached);
    }

    #[test]
    fn anti_alignment_is_degenerate() {
        let mut c = cbf();
        let d = c.demand(
            Vec2::new(-1.0, 0.0),
            Vec2::new(1.0, 0.0),
            Vec2::zeros(),
            &Matrix2::identity(),
        );
        assert!(d.degenerate && d.constraint.is_none());
    }
}
