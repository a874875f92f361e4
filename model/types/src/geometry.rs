//! The planar primitives a controller needs: the vector type, the 2-D cross product, the
//! quarter turn and the unit bearing.

#[allow(unused_imports)]
use crate::float::*;
use nalgebra::Vector2;

/// A planar vector (metres, metres per second, ...), in the common orientation frame.
pub type Vec2 = Vector2<f64>;

/// The 2-D cross product `a x b` (the z component of the 3-D one).
pub fn cross(a: &Vec2, b: &Vec2) -> f64 {
    a.x * b.y - a.y * b.x
}

/// `a` turned by +90 degrees.
pub fn perp(a: &Vec2) -> Vec2 {
    Vec2::new(-a.y, a.x)
}

/// The unit bearing from the origin towards `relative`, or `None` for a zero vector.
pub fn bearing(relative: &Vec2) -> Option<Vec2> {
    let norm = relative.norm();
    (norm > 0.0 && norm.is_finite()).then(|| relative / norm)
}
