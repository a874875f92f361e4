//! The leaders' planned motion, as every agent holds it. The formation translates as a whole:
//! every desired position is `p_i^d(t) = p_i^d(0) + offset(t)`, so the plan is one path of the
//! formation's offset (followers use its velocity as the b-mode target velocity). Fixed size and
//! `Copy`: sampling it never allocates, and a controller holds its own copy. Its vectors are in
//! space (a planar plan has `z = 0`); a circle lies in the horizontal plane.

#[allow(unused_imports)]
use crate::float::*;
use crate::geometry::Vec3;
use core::f64::consts::{FRAC_PI_2, PI};

/// Most vertices a waypoint path can have: the start, the waypoints and, when it repeats, the
/// start again.
pub const MAX_PLAN_VERTICES: usize = 64;

/// Where the formation's offset is at one instant, how fast it moves and accelerates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlanSample {
    pub offset: Vec3,
    pub velocity: Vec3,
    pub acceleration: Vec3,
}

/// A validated plan, ready to be sampled without allocation.
// The waypoints are held inline on purpose: a controller without a heap holds its own copy.
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Plan {
    /// Straight line at a constant velocity (m/s).
    ConstantVelocity { velocity: Vec3 },
    /// Straight segments through the vertices at `speed` (m/s).
    Waypoints(WaypointPath),
    /// A circle of `radius` (m) at `speed` (m/s), leaving the start along `start_heading_deg`.
    Circle {
        radius: f64,
        speed: f64,
        start_heading_deg: f64,
        clockwise: bool,
    },
}

/// The vertices of a waypoint path, starting at the origin, and the arc length at each.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WaypointPath {
    vertices: [Vec3; MAX_PLAN_VERTICES],
    arc: [f64; MAX_PLAN_VERTICES],
    len: usize,
    speed: f64,
    repeat: bool,
}

/// The waypoints do not fit [`MAX_PLAN_VERTICES`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TooManyWaypoints {
    pub vertices: usize,
}

impl core::fmt::Display for TooManyWaypoints {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(
            f,
            "a waypoint path of {} vertices does not fit the plan's {MAX_PLAN_VERTICES}",
            self.vertices
        )
    }
}

impl core::error::Error for TooManyWaypoints {}

/// A circle's turn at one instant: `+1` anticlockwise or `-1` clockwise, the rate (rad/s), the
/// start heading and the heading now (rad).
struct Turn {
    sign: f64,
    omega: f64,
    start: f64,
    heading: f64,
}

impl Turn {
    /// The turn of a circle of `radius` at `speed` from `start_heading_deg`, `t` s in (`t >= 0`).
    fn at(radius: f64, speed: f64, start_heading_deg: f64, clockwise: bool, t: f64) -> Turn {
        let sign = if clockwise { -1.0 } else { 1.0 };
        let omega = sign * speed / radius;
        let start = start_heading_deg.to_radians();
        Turn {
            sign,
            omega,
            start,
            heading: start + omega * t,
        }
    }
}

/// The unit vector of `heading` in the horizontal plane.
fn direction(heading: f64) -> Vec3 {
    Vec3::new(heading.cos(), heading.sin(), 0.0)
}

impl Plan {
    /// Straight segments from the origin through `points` (offsets from the start, metres) at
    /// `speed` (m/s); with `repeat`, the path closes back to the start and runs again,
    /// endlessly. The caller has checked that consecutive points differ.
    pub fn waypoints(points: &[Vec3], speed: f64, repeat: bool) -> Result<Plan, TooManyWaypoints> {
        let count = points.len() + 1 + usize::from(repeat);
        if count > MAX_PLAN_VERTICES {
            return Err(TooManyWaypoints { vertices: count });
        }
        let mut path = WaypointPath {
            vertices: [Vec3::zeros(); MAX_PLAN_VERTICES],
            arc: [0.0; MAX_PLAN_VERTICES],
            len: count,
            speed,
            repeat,
        };
        path.vertices[1..=points.len()].copy_from_slice(points);
        for k in 1..count {
            path.arc[k] = path.arc[k - 1] + (path.vertices[k] - path.vertices[k - 1]).norm();
        }
        Ok(Plan::Waypoints(path))
    }

    /// The plan at time `t` (seconds since the start; negative times read as 0).
    pub fn sample(&self, t: f64) -> PlanSample {
        let t = t.max(0.0);
        match self {
            Plan::ConstantVelocity { velocity } => PlanSample {
                offset: velocity * t,
                velocity: *velocity,
                acceleration: Vec3::zeros(),
            },
            Plan::Waypoints(path) => path.sample(t),
            Plan::Circle {
                radius,
                speed,
                start_heading_deg,
                clockwise,
            } => {
                let turn = Turn::at(*radius, *speed, *start_heading_deg, *clockwise, t);
                // Centre sits a quarter turn from the start heading, towards the turn.
                let to_centre = direction(turn.start + turn.sign * FRAC_PI_2) * *radius;
                let radial = direction(turn.heading - turn.sign * FRAC_PI_2) * *radius;
                PlanSample {
                    offset: to_centre + radial,
                    velocity: direction(turn.heading) * *speed,
                    acceleration: -radial * turn.omega * turn.omega,
                }
            }
        }
    }

    /// The plan's velocity at time `t`: [`Plan::sample`]'s, bit for bit, without its offset and
    /// acceleration (a follower reads only this, every step: two sines and cosines fewer).
    pub fn velocity(&self, t: f64) -> Vec3 {
        if let Plan::Circle {
            radius,
            speed,
            start_heading_deg,
            clockwise,
        } = *self
        {
            let turn = Turn::at(radius, speed, start_heading_deg, clockwise, t.max(0.0));
            return direction(turn.heading) * speed;
        }
        self.sample(t).velocity
    }

    /// The time after which the plan repeats itself, if it does (for endless soak runs).
    pub fn period(&self) -> Option<f64> {
        match self {
            Plan::ConstantVelocity { .. } => None,
            Plan::Waypoints(path) => path.repeat.then(|| path.total() / path.speed),
            Plan::Circle { radius, speed, .. } => Some(2.0 * PI * radius / speed),
        }
    }
}

impl WaypointPath {
    fn vertices(&self) -> &[Vec3] {
        &self.vertices[..self.len]
    }

    fn total(&self) -> f64 {
        self.arc[self.len - 1]
    }

    fn sample(&self, t: f64) -> PlanSample {
        let total = self.total();
        let mut s = self.speed * t;
        if self.repeat {
            s %= total;
        } else if s >= total {
            return PlanSample {
                offset: self.vertices[self.len - 1],
                velocity: Vec3::zeros(),
                acceleration: Vec3::zeros(),
            };
        }
        // Few vertices: a linear scan is fast and allocation-free.
        let arc = &self.arc[..self.len];
        let k = arc.iter().rposition(|&a| a <= s).unwrap_or(0);
        let k = k.min(self.vertices().len() - 2);
        let seg = self.vertices[k + 1] - self.vertices[k];
        let dir = seg / seg.norm();
        PlanSample {
            offset: self.vertices[k] + dir * (s - self.arc[k]),
            velocity: dir * self.speed,
            acceleration: Vec3::zeros(),
        }
    }
}
