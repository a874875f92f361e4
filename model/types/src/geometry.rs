//! The vector types a controller needs and the few primitives on them: vectors of the plane
//! and of space (`Vector<D>`), the 2-D cross product, the quarter turn, the unit bearing, and
//! the moves between a controller's `D` components and the three every message and the world
//! carry (a planar vector is the plane `z = 0` of space).

#[allow(unused_imports)]
use crate::float::*;
use nalgebra::SVector;

/// A vector of `D` components (metres, metres per second, ...), in the common orientation
/// frame.
pub type Vector<const D: usize> = SVector<f64, D>;

/// A planar vector.
pub type Vec2 = Vector<2>;

/// A vector in space; the world and every message hold their vectors so (z = 0 in the plane).
pub type Vec3 = Vector<3>;

/// The 2-D cross product `a x b` (the z component of the 3-D one).
pub fn cross(a: &Vec2, b: &Vec2) -> f64 {
    a.x * b.y - a.y * b.x
}

/// `a` turned by +90 degrees.
pub fn perp(a: &Vec2) -> Vec2 {
    Vec2::new(-a.y, a.x)
}

/// The unit bearing from the origin towards `relative`, or `None` for a zero vector.
pub fn bearing<const D: usize>(relative: &Vector<D>) -> Option<Vector<D>> {
    let norm = relative.norm();
    (norm > 0.0 && norm.is_finite()).then(|| relative / norm)
}

/// `v` with `E` components: its first `E`, zero beyond its own `D`. A planar vector is the plane
/// `z = 0` of space, and a planar controller takes the first two components of one in space.
pub fn resized<const D: usize, const E: usize>(v: &Vector<D>) -> Vector<E> {
    Vector::<E>::from_fn(|k, _| if k < D { v[k] } else { 0.0 })
}

/// The first `D` components of a message's vector (`D <= 3`).
pub fn from_wire<const D: usize>(v: &[f64; 3]) -> Vector<D> {
    resized(&Vec3::from(*v))
}

/// `v` as the three components of a message or of the world, zero beyond its own.
pub fn to_wire<const D: usize>(v: &Vector<D>) -> [f64; 3] {
    resized::<D, 3>(v).into()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_planar_vector_is_the_plane_z_0_of_space() {
        let v = Vec2::new(1.5, -2.0);
        assert_eq!(to_wire(&v), [1.5, -2.0, 0.0]);
        assert_eq!(from_wire::<2>(&to_wire(&v)), v);
        assert_eq!(from_wire::<3>(&[1.0, 2.0, 3.0]), Vec3::new(1.0, 2.0, 3.0));
        // The norm in space of a planar vector is the planar norm, bit for bit.
        let w = Vec3::from(to_wire(&v));
        assert_eq!(w.norm().to_bits(), v.norm().to_bits());
    }
}
