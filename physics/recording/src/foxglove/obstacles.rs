//! The scenario's obstacles in the scene, grey: spheres as spheres, boxes as cubes, vertical
//! cylinders as cylinders from the ground to above the highest robot (they are unbounded in
//! height), and in the plane discs as flat cylinders and boxes as flat cubes.

use super::{color, pose, Color, SpherePrimitive, Vector3};
use serde::Serialize;
use swarm_model::obstacles::Obstacle;
use swarm_model::Vec3;

/// How thick a planar obstacle is drawn (m).
const FLAT: f64 = 0.05;

#[derive(Debug, Serialize)]
pub(super) struct CubePrimitive {
    pose: super::Pose,
    size: Vector3,
    color: Color,
}

#[derive(Debug, Serialize)]
pub(super) struct CylinderPrimitive {
    pose: super::Pose,
    size: Vector3,
    bottom_scale: f64,
    top_scale: f64,
    color: Color,
}

/// The obstacles drawn, each kind in its primitive list.
#[derive(Debug, Default)]
pub(super) struct Drawn {
    pub spheres: Vec<SpherePrimitive>,
    pub cubes: Vec<CubePrimitive>,
    pub cylinders: Vec<CylinderPrimitive>,
}

fn grey() -> Color {
    color(0.55, 0.55, 0.55, 0.8)
}

fn size(x: f64, y: f64, z: f64) -> Vector3 {
    Vector3 { x, y, z }
}

/// `obstacles` as primitives; `planar` draws them flat at `z = 0`, else cylinders reach up to
/// `ceiling` (m).
pub(super) fn draw(obstacles: &[Obstacle], planar: bool, ceiling: f64) -> Drawn {
    let mut drawn = Drawn::default();
    let column = |centre: Vec3, radius: f64, height: f64| CylinderPrimitive {
        pose: pose(centre),
        size: size(2.0 * radius, 2.0 * radius, height),
        bottom_scale: 1.0,
        top_scale: 1.0,
        color: grey(),
    };
    for o in obstacles {
        match *o {
            Obstacle::Ball { centre, radius } if planar => {
                drawn.cylinders.push(column(centre, radius, FLAT));
            }
            Obstacle::Ball { centre, radius } => drawn.spheres.push(SpherePrimitive {
                pose: pose(centre),
                size: size(2.0 * radius, 2.0 * radius, 2.0 * radius),
                color: grey(),
            }),
            Obstacle::Cylinder { axis, radius } => {
                let centre = Vec3::new(axis[0], axis[1], 0.5 * ceiling);
                drawn.cylinders.push(column(centre, radius, ceiling));
            }
            Obstacle::Box { min, max } => {
                let extent = max - min;
                let height = if planar { FLAT } else { extent.z };
                drawn.cubes.push(CubePrimitive {
                    pose: pose((min + max) * 0.5),
                    size: size(extent.x, extent.y, height),
                    color: grey(),
                });
            }
        }
    }
    drawn
}
