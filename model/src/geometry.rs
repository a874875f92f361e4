//! Geometry of bearing formations in the plane and in space: bearings, projections, the
//! bearing Laplacian and its follower block, and the rigidity measures derived from it.
//! Positions are vectors in space (`z = 0` in the plane); `dimension` says how many of their
//! components count, and so the size `d` of each agent's block.

use nalgebra::{DMatrix, SMatrix};
pub use swarm_types::geometry::{bearing, cross, perp, resized, Vec2, Vec3, Vector};
pub use swarm_types::Dimension;

/// Floor for `log10|det B_ff|` in outputs: an exactly singular matrix would give `-inf`.
pub const LOG10_DET_FLOOR: f64 = -16.0;

/// A matrix whose smallest LU pivot is below this fraction of its largest one is treated as
/// numerically singular (rank deficient). Partial pivoting puts a rank deficiency at the
/// round-off level (~1e-16 relative), far below any pivot of a rigid formation.
pub const SINGULAR_PIVOT_RATIO: f64 = 1e-9;

/// The orthogonal projection `P_g = I - g g^T` onto the complement of the unit vector `g`.
pub fn projection<const D: usize>(g: &Vector<D>) -> SMatrix<f64, D, D> {
    SMatrix::<f64, D, D>::identity() - g * g.transpose()
}

/// Entry `(r, c)` of `P_g` on the first `d` components: the same numbers as [`projection`].
pub fn projection_entry(g: &Vec3, r: usize, c: usize) -> f64 {
    f64::from(u8::from(r == c)) - g[r] * g[c]
}

/// The bearing Laplacian (paper eq. 2) of the graph `edges` on `positions`, `dn x dn`.
/// Coincident endpoints have no bearing; such an edge contributes nothing.
pub fn bearing_laplacian(
    positions: &[Vec3],
    edges: &[(usize, usize)],
    dimension: Dimension,
) -> DMatrix<f64> {
    let (n, d) = (positions.len(), dimension.components());
    let mut b = DMatrix::zeros(d * n, d * n);
    for &(i, j) in edges {
        let Some(g) = bearing(&(positions[j] - positions[i])) else {
            continue;
        };
        for r in 0..d {
            for c in 0..d {
                let p = projection_entry(&g, r, c);
                b[(d * i + r, d * i + c)] += p;
                b[(d * j + r, d * j + c)] += p;
                b[(d * i + r, d * j + c)] -= p;
                b[(d * j + r, d * i + c)] -= p;
            }
        }
    }
    b
}

/// The rows and columns of `laplacian` that belong to `followers` (agent indices): `B_ff`.
pub fn follower_block(
    laplacian: &DMatrix<f64>,
    followers: &[usize],
    dimension: Dimension,
) -> DMatrix<f64> {
    let d = dimension.components();
    let m = d * followers.len();
    DMatrix::from_fn(m, m, |r, c| {
        laplacian[(d * followers[r / d] + r % d, d * followers[c / d] + c % d)]
    })
}

/// How far a square matrix is from singular, from one LU factorisation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Determinant {
    /// `log10|det|`, `-inf` for an exactly singular matrix (0 for an empty one).
    pub log10_abs: f64,
    /// Whether the smallest pivot is below [`SINGULAR_PIVOT_RATIO`] of the largest.
    pub numerically_singular: bool,
}

impl Determinant {
    /// `log10|det|` clamped to [`LOG10_DET_FLOOR`] for outputs and plots.
    pub fn log10_for_output(&self) -> f64 {
        self.log10_abs.max(LOG10_DET_FLOOR)
    }
}

/// `log10|det|` of a square matrix as the sum of the logs of its LU pivots, so that large
/// swarms neither underflow nor overflow.
pub fn determinant(matrix: DMatrix<f64>) -> Determinant {
    if matrix.nrows() == 0 {
        return Determinant {
            log10_abs: 0.0,
            numerically_singular: false,
        };
    }
    let lu = matrix.lu();
    let u = lu.u();
    let pivots = u.diagonal().map(f64::abs);
    let largest = pivots.max();
    let smallest = pivots.min();
    Determinant {
        log10_abs: pivots.iter().map(|p| p.log10()).sum(),
        // NaN pivots (a matrix with NaN entries) count as singular too.
        numerically_singular: smallest.partial_cmp(&(SINGULAR_PIVOT_RATIO * largest))
            != Some(std::cmp::Ordering::Greater),
    }
}

/// `det B_ff` of the graph `edges` on `positions`, for the agents `followers`.
pub fn follower_determinant(
    positions: &[Vec3],
    edges: &[(usize, usize)],
    followers: &[usize],
    dimension: Dimension,
) -> Determinant {
    determinant(follower_block(
        &bearing_laplacian(positions, edges, dimension),
        followers,
        dimension,
    ))
}

/// Numerical rank of a symmetric positive semi-definite matrix, relative to its largest
/// eigenvalue.
pub fn psd_rank(matrix: &DMatrix<f64>) -> usize {
    if matrix.nrows() == 0 {
        return 0;
    }
    let eig = matrix.clone().symmetric_eigenvalues();
    let largest = eig.iter().copied().fold(0.0, f64::max);
    eig.iter()
        .filter(|&&e| e > SINGULAR_PIVOT_RATIO * largest.max(f64::MIN_POSITIVE))
        .count()
}

/// Whether `n >= 2` points with bearings on `edges` are infinitesimally bearing rigid: the
/// bearing Laplacian has rank `dn - d - 1` (its kernel is the `d` translations and scaling).
pub fn is_bearing_rigid(
    positions: &[Vec3],
    edges: &[(usize, usize)],
    dimension: Dimension,
) -> bool {
    let (n, d) = (positions.len(), dimension.components());
    n >= 2 && psd_rank(&bearing_laplacian(positions, edges, dimension)) == d * n - d - 1
}

/// `|g1 x g2|` of two unit vectors in space: the sine of the angle between them, in the plane
/// as in space.
pub fn sin_between(g1: &Vec3, g2: &Vec3) -> f64 {
    g1.cross(g2).norm()
}

/// A scenario file's vector (2 or 3 components) in space, `z = 0` when it has two.
pub fn from_components(components: &[f64]) -> Vec3 {
    Vec3::from_fn(|k, _| components.get(k).copied().unwrap_or(0.0))
}

/// `v`'s horizontal part (`z = 0`): what a ground robot steers by in a scenario in space.
pub fn horizontal(v: &Vec3) -> Vec3 {
    Vec3::new(v.x, v.y, 0.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn unit(angle: f64) -> Vec2 {
        Vec2::new(angle.cos(), angle.sin())
    }

    proptest! {
        #[test]
        fn det_of_two_projections_is_sin_squared(a in -3.2f64..3.2, theta in 0.01f64..3.13) {
            let sum = projection(&unit(a)) + projection(&unit(a + theta));
            prop_assert!((sum.determinant() - theta.sin().powi(2)).abs() < 1e-12);
        }

        #[test]
        fn projection_is_symmetric_idempotent_and_kills_its_bearing(a in -3.2f64..3.2) {
            let g = unit(a);
            let p = projection(&g);
            prop_assert!((p * p - p).norm() < 1e-12);
            prop_assert!((p - p.transpose()).norm() < 1e-15);
            prop_assert!((p * g).norm() < 1e-15);
        }

        /// Followers that each sense only two earlier agents give a block lower-triangular
        /// B_ff, whose determinant is the product of sin^2 of the angles they subtend.
        #[test]
        fn chain_of_two_reference_followers_has_product_of_sines(
            offsets in proptest::collection::vec((-2.0f64..2.0, 0.5f64..2.0), 3..7)
        ) {
            // Two leaders, then each follower placed above the previous two agents.
            let mut pos = vec![Vec2::new(0.0, 0.0), Vec2::new(1.0, 0.0)];
            let mut edges = vec![(0, 1)];
            let mut expected = 0.0;
            for (dx, dy) in offsets {
                let k = pos.len();
                let (a, b) = (pos[k - 2], pos[k - 1]);
                let e = bearing(&(b - a)).unwrap();
                let p = (a + b) / 2.0 + e * (0.3 * dx) + perp(&e) * dy;
                let s = cross(&bearing(&(a - p)).unwrap(), &bearing(&(b - p)).unwrap());
                expected += (s * s).log10();
                pos.push(p);
                edges.push((k - 2, k));
                edges.push((k - 1, k));
            }
            let followers: Vec<usize> = (2..pos.len()).collect();
            let pos: Vec<Vec3> = pos.into_iter().map(|p| resized(&p)).collect();
            let bff = follower_block(&bearing_laplacian(&pos, &edges, PLANE), &followers, PLANE);
            let det = determinant(bff);
            prop_assert!((det.log10_abs - expected).abs() < 1e-8, "{} vs {}", det.log10_abs, expected);
        }
    }

    const PLANE: Dimension = Dimension::Plane;

    fn rigid(points: &[Vec2], edges: &[(usize, usize)]) -> bool {
        let lifted: Vec<Vec3> = points.iter().copied().map(|p| resized(&p)).collect();
        is_bearing_rigid(&lifted, edges, PLANE)
    }

    #[test]
    fn in_space_a_triangle_is_rigid_and_a_tetrahedron_needs_no_more_than_its_edges() {
        let tri = [Vec3::zeros(), Vec3::x(), Vec3::new(0.3, 0.8, 0.0)];
        let edges = [(0, 1), (1, 2), (0, 2)];
        assert!(is_bearing_rigid(&tri, &edges, Dimension::Space));
        let tet = [
            Vec3::zeros(),
            Vec3::x(),
            Vec3::new(0.3, 0.8, 0.0),
            Vec3::new(0.4, 0.3, 0.9),
        ];
        // A vertex on two bearings is fixed in space too (Henneberg growth).
        assert!(is_bearing_rigid(
            &tet,
            &[(0, 1), (1, 2), (0, 2), (0, 3), (1, 3)],
            Dimension::Space
        ));
        // On one bearing it slides along it.
        assert!(!is_bearing_rigid(
            &tet,
            &[(0, 1), (1, 2), (0, 2), (0, 3)],
            Dimension::Space
        ));
        // A planar framework in space: its block is the planar one beside the grounded
        // Laplacian of z (each bearing in the plane holds z too), so det multiplies.
        let pos = [Vec3::zeros(), Vec3::x(), Vec3::new(0.3, 0.8, 0.0)];
        let plane = follower_determinant(&pos, &edges, &[2], PLANE);
        let space = follower_determinant(&pos, &edges, &[2], Dimension::Space);
        assert!((space.log10_abs - (plane.log10_abs + 2f64.log10())).abs() < 1e-12);
    }

    #[test]
    fn triangle_is_rigid_square_cycle_and_collinear_points_are_not() {
        let tri = [
            Vec2::new(0.0, 0.0),
            Vec2::new(1.0, 0.0),
            Vec2::new(0.3, 0.8),
        ];
        assert!(rigid(&tri, &[(0, 1), (1, 2), (0, 2)]));
        let square = [
            Vec2::new(0.0, 0.0),
            Vec2::new(1.0, 0.0),
            Vec2::new(1.0, 1.0),
            Vec2::new(0.0, 1.0),
        ];
        assert!(!rigid(&square, &[(0, 1), (1, 2), (2, 3), (3, 0)]));
        // A diagonal makes the square rigid.
        assert!(rigid(&square, &[(0, 1), (1, 2), (2, 3), (3, 0), (0, 2)]));
        let line = [
            Vec2::new(0.0, 0.0),
            Vec2::new(1.0, 0.0),
            Vec2::new(2.0, 0.0),
        ];
        assert!(!rigid(&line, &[(0, 1), (1, 2), (0, 2)]));
    }

    #[test]
    fn follower_with_one_neighbour_makes_bff_singular() {
        let pos = [
            Vec2::new(0.0, 0.0),
            Vec2::new(1.0, 0.0),
            Vec2::new(0.5, 1.0),
        ];
        let pos = pos.map(|p| resized(&p));
        let bff = follower_block(
            &bearing_laplacian(&pos, &[(0, 1), (0, 2)], PLANE),
            &[2],
            PLANE,
        );
        let det = determinant(bff);
        assert!(det.numerically_singular);
        assert_eq!(det.log10_for_output(), LOG10_DET_FLOOR);
    }

    #[test]
    fn laplacian_rows_sum_to_zero_and_sensing_respects_range() {
        let pos = [
            Vec2::new(0.0, 0.0),
            Vec2::new(1.0, 0.0),
            Vec2::new(0.0, 2.0),
        ];
        let pos = pos.map(|p| resized(&p));
        let edges = crate::sensing::SensingRange::new(2.0).edges(&pos);
        assert_eq!(edges, vec![(0, 1), (0, 2)]);
        let b = bearing_laplacian(&pos, &edges, PLANE);
        for r in 0..6 {
            let row_x: f64 = (0..3).map(|j| b[(r, 2 * j)]).sum();
            let row_y: f64 = (0..3).map(|j| b[(r, 2 * j + 1)]).sum();
            assert!(row_x.abs() < 1e-15 && row_y.abs() < 1e-15);
        }
    }
}
