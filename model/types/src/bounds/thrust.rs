//! A quadrotor's input set: the accelerations `u` whose thrust `f = m (u + g e_z)` satisfies
//! `|f| <= f_max`, `f_z >= f_min` and a tilt from the vertical of at most `theta_max`. In terms of
//! `w = u + g e_z` (thrust per mass) it is a spherical sector about the vertical, cut below by a
//! plane: `|w| <= a_max`, `|w_h| <= tan(theta) w_z`, `w_z >= a_min`. Convex, and it holds hover
//! (`u = 0`) when `f_min < m g < f_max`, which validation asks.
//!
//! Every operation is closed form: membership, the nearest point (projection onto the cone,
//! then onto the ball, then, if that is below the plane, onto the disc the plane cuts) and the
//! support point.

#[allow(unused_imports)]
use crate::float::*;
use crate::geometry::Vec3;
use crate::parameters::{QuadrotorBounds, GRAVITY};

/// The thrust set of one quadrotor, per unit mass.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ThrustLimit {
    /// `g` (m/s^2).
    pub gravity: f64,
    /// `f_max / m` (m/s^2).
    pub max_accel: f64,
    /// `f_min / m` (m/s^2).
    pub min_accel: f64,
    /// `tan(theta_max)`.
    pub tan_tilt: f64,
}

impl ThrustLimit {
    pub fn new(q: &QuadrotorBounds) -> ThrustLimit {
        ThrustLimit {
            gravity: GRAVITY,
            max_accel: q.max_thrust / q.mass,
            min_accel: q.min_thrust / q.mass,
            tan_tilt: q.max_tilt_deg.to_radians().tan(),
        }
    }

    /// The largest acceleration delivered in every direction from hover: the distance from
    /// `w = g e_z` to the nearest of the set's boundaries (the ball's, the lift floor's, the tilt
    /// cone's). The ball `|u| <=` this lies inside the set.
    pub fn reach_from_hover(&self) -> f64 {
        let cone = self.tan_tilt.atan().sin() * self.gravity;
        (self.max_accel - self.gravity)
            .min(self.gravity - self.min_accel)
            .min(cone)
    }

    /// `u + g e_z`.
    fn thrust(&self, u: Vec3) -> Vec3 {
        Vec3::new(u.x, u.y, u.z + self.gravity)
    }

    fn acceleration(&self, w: Vec3) -> Vec3 {
        Vec3::new(w.x, w.y, w.z - self.gravity)
    }

    /// Whether `u` is inside, up to `slack` of each bound on each of the three conditions.
    /// NaN never is.
    pub fn admits(&self, u: Vec3, slack: impl Fn(f64) -> f64) -> bool {
        let w = self.thrust(u);
        let horizontal = w.x.hypot(w.y);
        w.norm() <= self.max_accel + slack(self.max_accel)
            && w.z >= self.min_accel - slack(self.min_accel)
            && horizontal <= self.tan_tilt * w.z + slack(self.max_accel)
    }

    /// The nearest input inside (`u` itself, bit for bit, when it is inside).
    pub fn clamp(&self, u: Vec3) -> Vec3 {
        if self.admits(u, |_| 0.0) {
            return u;
        }
        let w = self.thrust(u);
        // Onto the cone |w_h| <= k w_z: inside, at its apex (the polar cone), or onto the
        // generatrix in the half-plane of w.
        let k = self.tan_tilt;
        let h = w.x.hypot(w.y);
        let on_cone = if h <= k * w.z {
            w
        } else if k * h <= -w.z {
            Vec3::zeros()
        } else {
            let (dh, dz) = (k / (1.0 + k * k).sqrt(), 1.0 / (1.0 + k * k).sqrt());
            let along = h * dh + w.z * dz;
            let scale = along * dh / h;
            Vec3::new(w.x * scale, w.y * scale, along * dz)
        };
        // Onto the ball about the apex: the cone is closed under scaling, so cone then ball is
        // the projection onto both.
        let norm = on_cone.norm();
        let in_sector = if norm > self.max_accel {
            on_cone * (self.max_accel / norm)
        } else {
            on_cone
        };
        if in_sector.z >= self.min_accel {
            return self.acceleration(in_sector);
        }
        // Below the plane w_z = a_min: the nearest point lies on it, in the disc the sector cuts
        // there (radius a_min tan(theta), inside the ball when a_max cos(theta) >= a_min).
        let radius = self.min_accel * k;
        let s = if h > radius { radius / h } else { 1.0 };
        self.acceleration(Vec3::new(w.x * s, w.y * s, self.min_accel))
    }

    /// The input inside that goes furthest along `direction` and, where a face of points does
    /// (straight down: the bottom disc), the one nearest `near`.
    pub fn support(&self, direction: Vec3, near: Vec3) -> Vec3 {
        let k = self.tan_tilt;
        let norm = direction.norm();
        if norm.is_nan() || norm == 0.0 {
            return self.clamp(near);
        }
        let h = direction.x.hypot(direction.y);
        // Within the tilt of the vertical: the spherical cap's point along it.
        if h <= k * direction.z {
            return self.acceleration(direction * (self.max_accel / norm));
        }
        if h == 0.0 {
            // Straight down: the whole bottom disc; the point of it nearest `near`.
            let mut bottom = self.thrust(near);
            bottom.z = self.min_accel;
            return self.clamp(self.acceleration(bottom));
        }
        // Otherwise on the generatrix towards the direction's horizontal part: its top (the
        // rim) or its bottom, whichever goes further.
        let (ux, uy) = (direction.x / h, direction.y / h);
        let cos = 1.0 / (1.0 + k * k).sqrt();
        let rim = Vec3::new(ux * k * cos, uy * k * cos, cos) * self.max_accel;
        let bottom = Vec3::new(ux * k, uy * k, 1.0) * self.min_accel;
        let best = if direction.dot(&rim) >= direction.dot(&bottom) {
            rim
        } else {
            bottom
        };
        self.acceleration(best)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// A Crazyflie-class vehicle: 32 g, 0.6 N of thrust (1.9 times its weight), 35 degrees.
    fn limit() -> ThrustLimit {
        ThrustLimit::new(&QuadrotorBounds {
            mass: 0.032,
            max_thrust: 0.6,
            min_thrust: 0.05,
            max_tilt_deg: 35.0,
        })
    }

    fn exact(_: f64) -> f64 {
        1e-12
    }

    fn point() -> impl Strategy<Value = Vec3> {
        (-30.0f64..30.0, -30.0f64..30.0, -30.0f64..30.0).prop_map(|(x, y, z)| Vec3::new(x, y, z))
    }

    proptest! {
        /// The nearest point: inside, and no point inside found by sampling is nearer; a point
        /// inside is its own.
        #[test]
        fn clamp_is_the_nearest_point_inside(u in point(), probes in prop::collection::vec(point(), 64)) {
            let l = limit();
            let q = l.clamp(u);
            prop_assert!(l.admits(q, |_| 1e-9), "{q} outside");
            let d = (q - u).norm();
            for p in probes {
                let p = l.clamp(p);
                prop_assert!((p - u).norm() >= d - 1e-9, "{p} is nearer to {u} than {q}");
            }
            prop_assert!((l.clamp(q) - q).norm() < 1e-12);
        }

        /// The support point: inside, and at least as far along the direction as any point
        /// inside found by sampling.
        #[test]
        fn support_goes_furthest(direction in point(), probes in prop::collection::vec(point(), 64)) {
            prop_assume!(direction.norm() > 1e-3);
            let l = limit();
            let s = l.support(direction, Vec3::zeros());
            prop_assert!(l.admits(s, |_| 1e-9), "{s} outside");
            for p in probes {
                let p = l.clamp(p);
                prop_assert!(direction.dot(&p) <= direction.dot(&s) + 1e-9);
            }
        }
    }

    #[test]
    fn hover_is_inside_and_the_limits_are_the_thrust_and_the_tilt() {
        let l = limit();
        assert!(l.admits(Vec3::zeros(), exact));
        // Full thrust straight up: (0.6 / 0.032) - g = 8.94 m/s^2 up, no more.
        let up = l.support(Vec3::z(), Vec3::zeros());
        assert!((up.z - (0.6 / 0.032 - 9.81)).abs() < 1e-12 && up.x == 0.0);
        // Free fall is out: the thrust cannot be below f_min.
        assert!(!l.admits(Vec3::new(0.0, 0.0, -9.81), exact));
        // Far sideways both bind: the nearest thrust is full and tilted 35 degrees.
        let side = l.clamp(Vec3::new(100.0, 0.0, 0.0));
        let w = Vec3::new(side.x, side.y, side.z + 9.81);
        assert!((w.norm() - 0.6 / 0.032).abs() < 1e-9);
        assert!((w.x.atan2(w.z).to_degrees() - 35.0).abs() < 1e-9);
        // Holding height, the tilt allows |u_h| <= g tan(35 deg) = 6.87 m/s^2, no more.
        assert!(l.admits(Vec3::new(6.8, 0.0, 0.0), exact));
        assert!(!l.admits(Vec3::new(6.9, 0.0, 0.0), exact));
    }
}
