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

/// The obstacles within `reach` of a point, found through a grid of square columns in the
/// horizontal plane (cylinders are unbounded in height, and a swarm is a few layers deep): each
/// obstacle is listed in every column its box, grown by `reach`, touches, so one column holds
/// every obstacle within `reach` of a point in it, in the scenario's order. Built once; a query
/// allocates nothing.
#[derive(Clone, Debug, Default)]
pub struct ObstacleGrid {
    cell: f64,
    /// Each column's slice of `indices`.
    columns: std::collections::HashMap<(i64, i64), (u32, u32)>,
    indices: Vec<u32>,
}

impl ObstacleGrid {
    /// The grid of `obstacles` for queries within `reach` (m, positive).
    pub fn new(obstacles: &[Obstacle], reach: f64) -> ObstacleGrid {
        let cell = reach.max(1e-3);
        let column = |x: f64| (x / cell).floor() as i64;
        let mut lists: std::collections::BTreeMap<(i64, i64), Vec<u32>> = Default::default();
        for (k, o) in obstacles.iter().enumerate() {
            let (lo, hi) = o.horizontal_bounds();
            let (x0, x1) = (column(lo[0] - reach), column(hi[0] + reach));
            let (y0, y1) = (column(lo[1] - reach), column(hi[1] + reach));
            for cx in x0..=x1 {
                for cy in y0..=y1 {
                    lists.entry((cx, cy)).or_default().push(k as u32);
                }
            }
        }
        let mut columns = std::collections::HashMap::with_capacity(lists.len());
        let mut indices = Vec::new();
        for (key, list) in lists {
            columns.insert(key, (indices.len() as u32, list.len() as u32));
            indices.extend(list);
        }
        ObstacleGrid {
            cell,
            columns,
            indices,
        }
    }

    /// Indices of the obstacles that may lie within `reach` of `p` (a superset), ascending.
    pub fn near(&self, p: Vec3) -> &[u32] {
        // Most swarms have no obstacles: no hash to compute for them on every sensing.
        if self.indices.is_empty() {
            return &[];
        }
        let key = (
            (p.x / self.cell).floor() as i64,
            (p.y / self.cell).floor() as i64,
        );
        match self.columns.get(&key) {
            Some(&(start, len)) => &self.indices[start as usize..(start + len) as usize],
            None => &[],
        }
    }
}

impl Obstacle {
    /// The corners of the obstacle's box in the horizontal plane.
    fn horizontal_bounds(&self) -> ([f64; 2], [f64; 2]) {
        match *self {
            Obstacle::Ball { centre, radius } => (
                [centre.x - radius, centre.y - radius],
                [centre.x + radius, centre.y + radius],
            ),
            Obstacle::Cylinder { axis, radius } => (
                [axis[0] - radius, axis[1] - radius],
                [axis[0] + radius, axis[1] + radius],
            ),
            Obstacle::Box { min, max } => ([min.x, min.y], [max.x, max.y]),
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

    #[test]
    fn the_grid_finds_every_obstacle_within_reach_in_the_scenarios_order() {
        // A field of mixed obstacles, points all over it: what the grid lists holds every
        // obstacle within reach, in ascending order.
        let mut obstacles = Vec::new();
        for k in 0..60 {
            let (x, y) = ((k % 10) as f64 * 1.3 - 4.0, (k / 10) as f64 * 1.7 - 5.0);
            obstacles.push(match k % 3 {
                0 => Obstacle::Ball {
                    centre: Vec3::new(x, y, 1.0),
                    radius: 0.3,
                },
                1 => Obstacle::Cylinder {
                    axis: [x, y],
                    radius: 0.2,
                },
                _ => Obstacle::Box {
                    min: Vec3::new(x, y, 0.0),
                    max: Vec3::new(x + 0.8, y + 0.2, 2.0),
                },
            });
        }
        obstacles.push(Obstacle::Box {
            min: Vec3::new(-20.0, -20.0, 0.0),
            max: Vec3::new(-19.0, 20.0, 1.0),
        });
        let reach = 1.9;
        let grid = ObstacleGrid::new(&obstacles, reach);
        for i in 0..2000 {
            let t = i as f64;
            let p = Vec3::new(
                (t * 0.7391).sin() * 22.0,
                (t * 1.3117).cos() * 22.0,
                (t * 0.31).sin() * 3.0,
            );
            let near = grid.near(p);
            assert!(near.windows(2).all(|w| w[0] < w[1]));
            for (k, o) in obstacles.iter().enumerate() {
                if o.distance(p) <= reach {
                    assert!(near.contains(&(k as u32)), "obstacle {k} at {p}");
                }
            }
        }
    }
}
