//! Static obstacles of a scenario: balls (spheres in space, discs in the plane), vertical
//! cylinders of unbounded height (space) and axis-aligned boxes. Each answers the nearest point
//! of itself to a point, which is what a robot senses of it and what its barrier keeps away.

use crate::geometry::Vec3;

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Obstacle {
    /// A sphere, or a disc of a planar scenario (its centre at `z = 0`).
    Ball { centre: Vec3, radius: f64 },
    /// A vertical cylinder through `(x, y)` of unbounded height.
    Cylinder { axis: [f64; 2], radius: f64 },
    /// An axis-aligned box; in a planar scenario a rectangle (`z` unbounded).
    Box { min: Vec3, max: Vec3 },
}

impl Obstacle {
    /// The point of the obstacle nearest `p` (`p` itself inside).
    pub fn nearest_point(&self, p: Vec3) -> Vec3 {
        match *self {
            Obstacle::Ball { centre, radius } => {
                let away = p - centre;
                let d = away.norm();
                if d <= radius {
                    p
                } else {
                    centre + away * (radius / d)
                }
            }
            Obstacle::Cylinder { axis, radius } => {
                let (dx, dy) = (p.x - axis[0], p.y - axis[1]);
                let d = dx.hypot(dy);
                if d <= radius {
                    p
                } else {
                    let s = radius / d;
                    Vec3::new(axis[0] + dx * s, axis[1] + dy * s, p.z)
                }
            }
            Obstacle::Box { min, max } => Vec3::new(
                p.x.clamp(min.x, max.x),
                p.y.clamp(min.y, max.y),
                p.z.clamp(min.z, max.z),
            ),
        }
    }

    /// How far `p` is from the obstacle (0 inside or on it).
    pub fn distance(&self, p: Vec3) -> f64 {
        (p - self.nearest_point(p)).norm()
    }

    /// Whether two obstacles share a point.
    pub fn overlaps(&self, other: &Obstacle) -> bool {
        use Obstacle::{Ball, Box, Cylinder};
        match (*self, *other) {
            (Ball { centre, radius }, o) | (o, Ball { centre, radius }) => {
                o.distance(centre) <= radius
            }
            (
                Cylinder {
                    axis: a,
                    radius: ra,
                },
                Cylinder {
                    axis: b,
                    radius: rb,
                },
            ) => (a[0] - b[0]).hypot(a[1] - b[1]) <= ra + rb,
            (Cylinder { axis, radius }, Box { min, max })
            | (Box { min, max }, Cylinder { axis, radius }) => {
                let nearest = [axis[0].clamp(min.x, max.x), axis[1].clamp(min.y, max.y)];
                (axis[0] - nearest[0]).hypot(axis[1] - nearest[1]) <= radius
            }
            (Box { min: a0, max: a1 }, Box { min: b0, max: b1 }) => {
                (0..3).all(|k| a0[k] <= b1[k] && b0[k] <= a1[k])
            }
        }
    }

    /// What it is called in messages.
    pub fn kind(&self) -> &'static str {
        match self {
            Obstacle::Ball { .. } => "ball",
            Obstacle::Cylinder { .. } => "cylinder",
            Obstacle::Box { .. } => "box",
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_points_and_distances_are_those_of_the_shapes() {
        let ball = Obstacle::Ball {
            centre: Vec3::new(1.0, 0.0, 0.0),
            radius: 0.5,
        };
        assert!((ball.distance(Vec3::new(3.0, 0.0, 0.0)) - 1.5).abs() < 1e-15);
        assert_eq!(ball.distance(Vec3::new(1.2, 0.0, 0.0)), 0.0);
        let cylinder = Obstacle::Cylinder {
            axis: [0.0, 0.0],
            radius: 1.0,
        };
        // Height does not matter: the nearest point is level with the robot.
        let q = cylinder.nearest_point(Vec3::new(0.0, 3.0, 7.0));
        assert!((q - Vec3::new(0.0, 1.0, 7.0)).norm() < 1e-15);
        let cube = Obstacle::Box {
            min: Vec3::new(0.0, 0.0, 0.0),
            max: Vec3::new(1.0, 1.0, 1.0),
        };
        // Beyond a corner, the corner; beyond a face, straight onto it.
        assert!((cube.distance(Vec3::new(2.0, 2.0, 2.0)) - 3f64.sqrt()).abs() < 1e-15);
        assert!((cube.distance(Vec3::new(0.5, -2.0, 0.5)) - 2.0).abs() < 1e-15);
    }

    #[test]
    fn overlaps_are_found_between_every_pair_of_kinds() {
        let ball = |x: f64| Obstacle::Ball {
            centre: Vec3::new(x, 0.0, 0.0),
            radius: 0.5,
        };
        let cylinder = |x: f64| Obstacle::Cylinder {
            axis: [x, 0.0],
            radius: 0.5,
        };
        let cube = |x: f64| Obstacle::Box {
            min: Vec3::new(x, -0.5, -0.5),
            max: Vec3::new(x + 1.0, 0.5, 0.5),
        };
        assert!(ball(0.0).overlaps(&ball(0.9)) && !ball(0.0).overlaps(&ball(1.1)));
        assert!(ball(0.0).overlaps(&cylinder(0.9)) && !cylinder(1.1).overlaps(&ball(0.0)));
        assert!(ball(0.0).overlaps(&cube(0.4)) && !cube(0.6).overlaps(&ball(0.0)));
        assert!(cylinder(0.0).overlaps(&cylinder(0.9)) && !cylinder(0.0).overlaps(&cylinder(1.1)));
        assert!(cylinder(0.0).overlaps(&cube(0.4)) && !cube(0.6).overlaps(&cylinder(0.0)));
        assert!(cube(0.0).overlaps(&cube(0.9)) && !cube(0.0).overlaps(&cube(1.1)));
    }
}
