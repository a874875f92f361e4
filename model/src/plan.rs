//! The leaders' planned motion. The formation translates as a whole: every desired position is
//! `p_i^d(t) = p_i^d(0) + offset(t)`, so the plan is one path of the formation's offset, known to
//! every agent (followers use its velocity as the b-mode target velocity).

use crate::geometry::{Dimension, Vec3};
use serde::Deserialize;
pub use swarm_types::plan::{Plan, PlanSample, TooManyWaypoints, MAX_PLAN_VERTICES};

/// The planned path of the formation, as written in a scenario's `[plan]` table.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum PlanSpec {
    /// Straight line at a constant velocity (m/s).
    ConstantVelocity { velocity: Vec<f64> },
    /// Straight segments through `points` (offsets from the start, metres) at `speed` (m/s);
    /// with `repeat`, the path closes back to the start and runs again, endlessly.
    Waypoints {
        points: Vec<Vec<f64>>,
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

impl PlanSpec {
    /// The plan this spec describes; the caller has validated it (see [`PlanSpec::violations`]).
    pub fn plan(&self) -> Result<Plan, TooManyWaypoints> {
        Ok(match self {
            PlanSpec::ConstantVelocity { velocity } => Plan::ConstantVelocity {
                velocity: crate::geometry::from_components(velocity),
            },
            PlanSpec::Waypoints {
                points,
                speed,
                repeat,
            } => {
                let points: Vec<Vec3> = points
                    .iter()
                    .map(|p| crate::geometry::from_components(p))
                    .collect();
                Plan::waypoints(&points, *speed, *repeat)?
            }
            PlanSpec::Circle {
                radius,
                speed,
                start_heading_deg,
                clockwise,
            } => Plan::Circle {
                radius: *radius,
                speed: *speed,
                start_heading_deg: *start_heading_deg,
                clockwise: *clockwise,
            },
        })
    }
}

impl PlanSpec {
    /// Every rule this plan breaks in a scenario of `dimension`, as `(field, value, rule)`.
    pub fn violations(&self, dimension: Dimension) -> Vec<(String, String, String)> {
        let mut out = Vec::new();
        let d = dimension.components();
        let length_rule = format!("must have {d} components (dimension = {d})");
        let mut check = |field: &str, value: f64, ok: bool, rule: &'static str| {
            if !ok {
                out.push((
                    format!("plan.{field}"),
                    format!("{value}"),
                    rule.to_string(),
                ));
            }
        };
        match self {
            PlanSpec::ConstantVelocity { velocity } => {
                if velocity.len() != d {
                    out.push(("plan.velocity".into(), format!("{velocity:?}"), length_rule));
                    return out;
                }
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
                if points.len() + 2 > MAX_PLAN_VERTICES {
                    out.push((
                        "plan.points".into(),
                        format!("{} points", points.len()),
                        "at most 62 points (a plan holds 64 vertices: the start, the points and the start again when it repeats)".into(),
                    ));
                }
                if points.is_empty() {
                    out.push((
                        "plan.points".into(),
                        "[]".into(),
                        "needs at least one point".into(),
                    ));
                }
                let mut prev = Vec3::zeros();
                for (k, p) in points.iter().enumerate() {
                    if p.len() != d {
                        out.push((
                            format!("plan.points[{k}]"),
                            format!("{p:?}"),
                            length_rule.clone(),
                        ));
                        continue;
                    }
                    let point = crate::geometry::from_components(p);
                    let ok = p.iter().all(|c| c.is_finite()) && (point - prev).norm() > 1e-9;
                    if !ok {
                        out.push((
                            format!("plan.points[{k}]"),
                            format!("{p:?}"),
                            "must be finite and differ from the point before it (the first from the origin)".into(),
                        ));
                    }
                    prev = point;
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

    fn p2(x: f64, y: f64) -> Vec3 {
        Vec3::new(x, y, 0.0)
    }

    fn plan_of(spec: PlanSpec) -> Plan {
        spec.plan().unwrap()
    }

    fn finite_difference(plan: &Plan, t: f64) -> (Vec3, Vec3) {
        let h = 1e-5;
        let (a, b, c) = (plan.sample(t - h), plan.sample(t), plan.sample(t + h));
        let v = (c.offset - a.offset) / (2.0 * h);
        let acc = (c.offset - 2.0 * b.offset + a.offset) / (h * h);
        (v, acc)
    }

    #[test]
    fn circle_starts_at_origin_along_heading_and_is_consistent() {
        for clockwise in [false, true] {
            let plan = plan_of(PlanSpec::Circle {
                radius: 2.0,
                speed: 0.5,
                start_heading_deg: 30.0,
                clockwise,
            });
            let s0 = plan.sample(0.0);
            assert!(s0.offset.norm() < 1e-12);
            let h = 30f64.to_radians();
            assert!((s0.velocity - p2(h.cos(), h.sin()) * 0.5).norm() < 1e-12);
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
    fn the_velocity_alone_is_the_samples_bit_for_bit() {
        let plans = [
            PlanSpec::Circle {
                radius: 69.4,
                speed: 0.2,
                start_heading_deg: -37.0,
                clockwise: true,
            },
            PlanSpec::Circle {
                radius: 2.0,
                speed: 0.5,
                start_heading_deg: 30.0,
                clockwise: false,
            },
            PlanSpec::Waypoints {
                points: vec![vec![1.0, 0.0], vec![1.0, 1.0]],
                speed: 0.5,
                repeat: true,
            },
        ];
        for spec in plans {
            let plan = plan_of(spec);
            for t in [-1.0, 0.0, 1e-3, 0.7, 3.0, 11.0, 3600.0] {
                let (alone, sampled) = (plan.velocity(t), plan.sample(t).velocity);
                assert_eq!(
                    alone.map(f64::to_bits),
                    sampled.map(f64::to_bits),
                    "t = {t}"
                );
            }
        }
    }

    #[test]
    fn waypoints_move_at_speed_and_repeat() {
        let plan = plan_of(PlanSpec::Waypoints {
            points: vec![vec![1.0, 0.0], vec![1.0, 1.0]],
            speed: 0.5,
            repeat: true,
        });
        let total = 2.0 + 2f64.sqrt();
        assert!((plan.period().unwrap() - total / 0.5).abs() < 1e-12);
        assert!((plan.sample(1.0).offset - p2(0.5, 0.0)).norm() < 1e-12);
        assert!((plan.sample(3.0).offset - p2(1.0, 0.5)).norm() < 1e-12);
        assert!((plan.sample(3.0).velocity - p2(0.0, 0.5)).norm() < 1e-12);
        let p = plan.period().unwrap();
        assert!((plan.sample(p + 1.0).offset - p2(0.5, 0.0)).norm() < 1e-9);
    }

    #[test]
    fn waypoints_without_repeat_stop_at_the_end() {
        let plan = plan_of(PlanSpec::Waypoints {
            points: vec![vec![2.0, 0.0]],
            speed: 1.0,
            repeat: false,
        });
        let s = plan.sample(10.0);
        assert_eq!(s.offset, p2(2.0, 0.0));
        assert_eq!(s.velocity, Vec3::zeros());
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
        .violations(Dimension::Plane);
        assert_eq!(v.len(), 2);
        assert_eq!(v[0].0, "plan.radius");
        let v = PlanSpec::Waypoints {
            points: vec![vec![0.0, 0.0]],
            speed: 1.0,
            repeat: false,
        }
        .violations(Dimension::Plane);
        assert_eq!(v[0].0, "plan.points[0]");
    }
}
