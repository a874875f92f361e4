//! What differs between a controller in the plane and one in space, and nothing else: the
//! controller is one implementation generic over its dimension `D`, and asks [`Space`] for
//! the few rules whose formulas depend on it (docs/METHOD.md, "The method in space").

use crate::targets::{self, Target};
use nalgebra::{Matrix2, SMatrix};
use swarm_types::config::DynamicsKind;
#[allow(unused_imports)]
use swarm_types::float::*;
use swarm_types::geometry::{cross, Vec3, Vector};

/// The rules of the method that depend on the dimension `D`, implemented by [`Euclidean`] for
/// the plane (`D = 2`, the paper's formulas as printed) and for space (`D = 3`).
pub trait Space<const D: usize> {
    /// What a follower remembers of its desired position's side of the reference base, for an
    /// agent exactly on the base's line (or axis).
    type Side: Copy + core::fmt::Debug;

    /// The side of the base `j1 j2` the desired position lies on, from the desired bearings.
    fn desired_side(g1: &Vector<D>, g2: &Vector<D>) -> Self::Side;

    /// `|g1 x g2|` of two unit bearings: the sine of the angle between them.
    fn non_collinearity(g1: &Vector<D>, g2: &Vector<D>) -> f64;

    /// The bearing-guided target from the references' relative positions and desired bearings.
    fn bearing_guided(r1: Vector<D>, r2: Vector<D>, g1: Vector<D>, g2: Vector<D>) -> Target<D>;

    /// The rigidity-critical apex on the base `r1 r2` with legs `eta`.
    fn rigidity_critical(r1: Vector<D>, r2: Vector<D>, eta: f64, side: Self::Side) -> Target<D>;

    /// `h(v)` of the control-affine model `v' = h(v) u` (paper eq. 1).
    fn input_map(
        dynamics: DynamicsKind,
        heading: f64,
        speed: f64,
        min_speed: f64,
    ) -> SMatrix<f64, D, D>;

    /// `h^-1`.
    fn inverse_input_map(h: &SMatrix<f64, D, D>) -> SMatrix<f64, D, D>;
}

/// Euclidean geometry of the plane and of space.
#[derive(Clone, Copy, Debug)]
pub struct Euclidean;

impl Space<2> for Euclidean {
    /// The sign of `g^d_ij1 x g^d_ij2`.
    type Side = f64;

    fn desired_side(g1: &Vector<2>, g2: &Vector<2>) -> f64 {
        cross(g1, g2).signum()
    }

    fn non_collinearity(g1: &Vector<2>, g2: &Vector<2>) -> f64 {
        cross(g1, g2).abs()
    }

    fn bearing_guided(r1: Vector<2>, r2: Vector<2>, g1: Vector<2>, g2: Vector<2>) -> Target<2> {
        targets::bearing_guided(r1, r2, g1, g2)
    }

    fn rigidity_critical(r1: Vector<2>, r2: Vector<2>, eta: f64, side: f64) -> Target<2> {
        targets::rigidity_critical(r1, r2, eta, side)
    }

    fn input_map(dynamics: DynamicsKind, heading: f64, speed: f64, min_speed: f64) -> Matrix2<f64> {
        crate::input_map::input_map(dynamics, heading, speed, min_speed)
    }

    fn inverse_input_map(h: &Matrix2<f64>) -> Matrix2<f64> {
        crate::input_map::inverse_input_map(h)
    }
}

impl Space<3> for Euclidean {
    /// `-(g^d_ij1 + g^d_ij2)`: from the references towards the desired position.
    type Side = Vec3;

    fn desired_side(g1: &Vec3, g2: &Vec3) -> Vec3 {
        -(g1 + g2)
    }

    fn non_collinearity(g1: &Vec3, g2: &Vec3) -> f64 {
        g1.cross(g2).norm()
    }

    fn bearing_guided(r1: Vec3, r2: Vec3, g1: Vec3, g2: Vec3) -> Target<3> {
        targets::bearing_guided_in_space(r1, r2, g1, g2)
    }

    fn rigidity_critical(r1: Vec3, r2: Vec3, eta: f64, side: Vec3) -> Target<3> {
        targets::rigidity_critical_in_space(r1, r2, eta, side)
    }

    /// `h = I`: every model that flies commands an acceleration (a differential drive's
    /// controller is always planar, see `FormationController::new`).
    fn input_map(_: DynamicsKind, _: f64, _: f64, _: f64) -> SMatrix<f64, 3, 3> {
        SMatrix::<f64, 3, 3>::identity()
    }

    /// `h = I`, so `h^-1 = I`: nothing to invert.
    fn inverse_input_map(_: &SMatrix<f64, 3, 3>) -> SMatrix<f64, 3, 3> {
        SMatrix::<f64, 3, 3>::identity()
    }
}
