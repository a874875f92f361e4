//! The leaders' planned motion. The formation translates as a whole: every desired position is
//! `p_i^d(t) = p_i^d(0) + offset(t)`, so the plan is one path of the formation's offset, known to
//! every agent (followers use its velocity as the b-mode target velocity).

use crate::geometry::Vec2;
use serde::Deserialize;

/// The planned path of the formation, as written in a scenario's `[plan]` table.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum PlanSpec {
    /// Straight line at a constant velocity (m/s).
    ConstantVelocity { velocity: [f64; 2] },
    /// Straight segments through `points` (offsets from the start, metres) at `speed` (m/s);
    /// with `repeat`, the path closes back to the start and runs again, endlessly.
    Waypoints {
        points: Vec<[f64; 2]>,
        speed: f64,
        #[serde(default)]
        repeat: bool,
    },
    /// A circle of `radius` (m) at `speed` (m/s), leaving the start along `start_heading_deg`.
    Circle {
        radius: f64,
        speed: f64,
        #[serde(default)]
        start_heading_deg: f64,
        #[serde(default)]
        clockwise: bool,
    },
}

/// Where the formation's offset is at one instant, how fast it moves and accelerates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlanSample {
    pub offset: Vec2,
    pub velocity: Vec2,
    pub acceleration: Vec2,
}

/// A validated plan, ready to be sampled without allocation.
#[derive(Clone, Debug, PartialEq)]
pub struct Plan {
    spec: PlanSpec,
    /// Waypoints only: the vertices of the path, starting at the origin.
    vertices: Vec<Vec2>,
    /// Waypoints only: cumulative arc length at each vertex.
    arc: Vec<f64>,
}

impl Plan {
    /// Builds a plan; the caller has validated `spec` (see [`PlanSpec::violations`]).
    pub fn new(spec: PlanSpec) -> Self {
        let mut vertices = Vec::new();
        let mut arc = Vec::new();
        if let PlanSpec::Waypoints { points, repeat, .. } = &spec {
            vertices.push(Vec2::zeros());
            vertices.extend(points.iter().map(|p| Vec2::new(p[0], p[1])));
            if *repeat {
                vertices.push(Vec2::zeros());
            }
            arc.push(0.0);
            for k in 1..vertices.len() {
                arc.push(arc[k - 1] + (vertices[k] - vertices[k - 1]).norm());
            }
        }
        Plan {
            spec,
            vertices,
            arc,
        }
    }

    pub fn spec(&self) -> &PlanSpec {
        &self.spec
    }

    /// The plan at time `t` (seconds since the start; negative times read as 0).
    pub fn sample(&self, t: f64) -> PlanSample {
        let t = t.max(0.0);
        match &self.spec {
            PlanSpec::ConstantVelocity { velocity } => {
                let v = Vec2::new(velocity[0], velocity[1]);
                PlanSample {
                    offset: v * t,
                    velocity: v,
                    acceleration: Vec2::zeros(),
                }
            }
            PlanSpec::Waypoints { speed, repeat, .. } => self.sample_waypoints(*speed, *repeat, t),
            PlanSpec::Circle {
                radius,
                speed,
                start_heading_deg,
                clockwise,
            } => {
                let sign = if *clockwise { -1.0 } else { 1.0 };
                let omega = sign * speed / radius;
                let h0 = start_heading_deg.to_radians();
                let heading = h0 + omega * t;
                let dir = |a: f64| Vec2::new(a.cos(), a.sin());
                // Centre sits a quarter turn from the start heading, towards the turn.
                let to_centre = dir(h0 + sign * std::f64::consts::FRAC_PI_2) * *radius;
                let radial = dir(heading - sign * std::f64::consts::FRAC_PI_2) * *radius;
                PlanSample {
                    offset: to_centre + radial,
                    velocity: dir(heading) * *speed,
                    acceleration: -radial * omega * omega,
                }
            }
        }
    }

    fn sample_waypoints(&self, speed: f64, repeat: bool, t: f64) -> PlanSample {
        let total = *self.arc.last().expect("waypoint plan has vertices");
        let mut s = speed * t;
        if repeat {
            s %= total;
        } else if s >= total {
            return PlanSample {
                offset: *self.vertices.last().expect("vertices"),
                velocity: Vec2::zeros(),
                acceleration: Vec2::zeros(),
            };
        }
        // Few vertices: a linear scan is fast and allocation-free.
        let k = self.arc.iter().rposition(|&a| a <= s).unwrap_or(0);
        let k = k.min(self.vertices.len() - 2);
        let seg = self.vertices[k + 1] - self.vertices[k];
        let dir = seg / seg.norm();
        PlanSample {
            offset: self.vertices[k] + dir * (s - self.arc[k]),
            velocity: dir * speed,
            acceleration: Vec2::zeros(),
        }
    }

    /// The time after which the plan repeats itself, if it does (for endless soak runs).
    pub fn period(&self) -> Option<f64> {
        match &self.spec {
            PlanSpec::ConstantVelocity { .. } => None,
            PlanSpec::Waypoints { speed, repeat, .. } => {
                repeat.then(|| self.arc.last().copied().unwrap_or(0.0) / speed)
            }
            PlanSpec::Circle { radius, speed, .. } => {
                Some(2.0 * std::f64::consts::PI * radius / speed)
            }
        }
    }
}

impl PlanSpec {
    /// Every rule this plan breaks, as `(field, value, rule)`.
    pub fn violations(&self) -> Vec<(String, String, &'static str)> {
        let mut out = Vec::new();
        let mut check = |field: &str, value: f64, ok: bool, rule: &'static str| {
            if !ok {
                out.push((format!("plan.{field}"), format!("{value}"), rule));
            }
        };
        match self {
            PlanSpec::ConstantVelocity { velocity } => {
                for (k, v) in velocity.iter().enumerate() {
                    check(
                        &format!("velocity[{k}]"),
                        *v,
                        v.is_finite(),
                        "must be finite",
                    );
                }
            }
            PlanSpec::Waypoints { points, speed, .. } => {
                check(
                    "speed",
                    *speed,
                    speed.is_finite() && *speed > 0.0,
                    "must be > 0",
                );
                if points.is_empty() {
                    out.push((
                        "plan.points".into(),
                        "[]".into(),
                        "needs at least one point",
                    ));
                }
                let mut prev = [0.0, 0.0];
                for (k, p) in points.iter().enumerate() {
                    let len = ((p[0] - prev[0]).powi(2) + (p[1] - prev[1]).powi(2)).sqrt();
                    let ok = p.iter().all(|c| c.is_finite()) && len > 1e-9;
                    if !ok {
                        out.push((
                            format!("plan.points[{k}]"),
                            format!("{p:?}"),
                            "must be finite and differ from the point before it (the first from [0, 0])",
                        ));
                    }
                    prev = *p;
                }
            }
            PlanSpec::Circle {
                radius,
                speed,
                start_heading_deg,
                ..
            } => {
                check(
                    "radius",
                    *radius,
                    radius.is_finite() && *radius > 0.0,
                    "must be > 0",
                );
                check(
                    "speed",
                    *speed,
                    speed.is_finite() && *speed > 0.0,
                    "must be > 0",
                );
                check(
                    "start_heading_deg",
                    *start_heading_deg,
                    start_heading_deg.is_finite(),
                    "must be finite",
                );
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn finite_difference(plan: &Plan, t: f64) -> (Vec2, Vec2) {
        let h = 1e-5;
        let (a, b, c) = (plan.sample(t - h), plan.sample(t), plan.sample(t + h));
        let v = (c.offset - a.offset) / (2.0 * h);
        let acc = (c.offset - 2.0 * b.offset + a.offset) / (h * h);
        (v, acc)
    }

    #[test]
    fn circle_starts_at_origin_along_heading_and_is_consistent() {
        for clockwise in [false, true] {
            let plan = Plan::new(PlanSpec::Circle {
                radius: 2.0,
                speed: 0.5,
                start_heading_deg: 30.0,
                clockwise,
            });
            let s0 = plan.sample(0.0);
            assert!(s0.offset.norm() < 1e-12);
            let h = 30f64.to_radians();
            assert!((s0.velocity - Vec2::new(h.cos(), h.sin()) * 0.5).norm() < 1e-12);
            for t in [0.7, 3.0, 11.0] {
                let (v, a) = finite_difference(&plan, t);
                let s = plan.sample(t);
                assert!((v - s.velocity).norm() < 1e-6);
                assert!((a - s.acceleration).norm() < 1e-3);
                assert!((s.acceleration.norm() - 0.25 / 2.0).abs() < 1e-12);
            }
            let period = plan.period().unwrap();
            assert!(plan.sample(period).offset.norm() < 1e-9);
        }
    }

    #[test]
    fn waypoints_move_at_speed_and_repeat() {
        let plan = Plan::new(PlanSpec::Waypoints {
            points: vec![[1.0, 0.0], [1.0, 1.0]],
            speed: 0.5,
            repeat: true,
        });
        let total = 2.0 + 2f64.sqrt();
        assert!((plan.period().unwrap() - total / 0.5).abs() < 1e-12);
        assert!((plan.sample(1.0).offset - Vec2::new(0.5, 0.0)).norm() < 1e-12);
        assert!((plan.sample(3.0).offset - Vec2::new(1.0, 0.5)).norm() < 1e-12);
        assert!((plan.sample(3.0).velocity - Vec2::new(0.0, 0.5)).norm() < 1e-12);
        let p = plan.period().unwrap();
        assert!((plan.sample(p + 1.0).offset - Vec2::new(0.5, 0.0)).norm() < 1e-9);
    }

    #[test]
    fn waypoints_without_repeat_stop_at_the_end() {
        let plan = Plan::new(PlanSpec::Waypoints {
            points: vec![[2.0, 0.0]],
            speed: 1.0,
            repeat: false,
        });
        let s = plan.sample(10.0);
        assert_eq!(s.offset, Vec2::new(2.0, 0.0));
        assert_eq!(s.velocity, Vec2::zeros());
        assert!(plan.period().is_none());
    }

    #[test]
    fn bad_plans_name_the_field() {
        let v = PlanSpec::Circle {
            radius: -1.0,
            speed: 0.0,
            start_heading_deg: 0.0,
            clockwise: false,
        }
        .violations();
        assert_eq!(v.len(), 2);
        assert_eq!(v[0].0, "plan.radius");
        let v = PlanSpec::Waypoints {
            points: vec![[0.0, 0.0]],
            speed: 1.0,
            repeat: false,
        }
        .violations();
        assert_eq!(v[0].0, "plan.points[0]");
    }
}
