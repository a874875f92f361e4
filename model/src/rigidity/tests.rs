//! The sparse monitor against the dense reference (`geometry::follower_determinant`, and
//! nalgebra's symmetric eigenvalues of the same `B_ff`).

use super::*;
use crate::geometry::{bearing_laplacian, follower_block, follower_determinant};
use crate::sensing::SensingRange;
use proptest::prelude::*;

const PLANE: Dimension = Dimension::Plane;

fn p2(x: f64, y: f64) -> Vec3 {
    Vec3::new(x, y, 0.0)
}

fn dense_min_eigenvalue(positions: &[Vec3], edges: &[(usize, usize)], followers: &[usize]) -> f64 {
    let b = follower_block(
        &bearing_laplacian(positions, edges, PLANE),
        followers,
        PLANE,
    );
    b.symmetric_eigenvalues()
        .iter()
        .copied()
        .fold(f64::INFINITY, f64::min)
}

/// A Henneberg-grown formation: two leaders, then each agent 1 m from two earlier ones at an
/// angle, so the graph is bearing rigid; `lambda` decides which other pairs are sensed too.
fn grown(angles: &[(usize, usize, f64)]) -> Vec<Vec3> {
    let mut p = vec![p2(0.0, 0.0), p2(1.0, 0.0)];
    for &(a, b, turn) in angles {
        let (a, b) = (a % p.len(), b % p.len());
        let (pa, pb) = (p[a], p[b]);
        let base = if a == b { p2(1.0, 0.0) } else { pb - pa };
        let angle = base.y.atan2(base.x) + turn;
        p.push(pa + p2(angle.cos(), angle.sin()));
    }
    p
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn sparse_and_dense_agree_on_rigid_and_non_rigid_graphs(
        angles in prop::collection::vec((0usize..64, 0usize..64, 0.4f64..2.7), 1..62),
        lambda in 0.9f64..2.5,
        drop_every in 0usize..5,
    ) {
        let positions = grown(&angles);
        let n = positions.len();
        let mut edges = SensingRange::new(lambda).edges(&positions);
        if drop_every > 0 {
            // Remove some edges: often no longer rigid.
            edges = edges.into_iter().enumerate().filter(|(k, _)| k % (drop_every + 2) != 0).map(|e| e.1).collect();
        }
        let followers: Vec<usize> = (2..n).collect();
        let dense = follower_determinant(&positions, &edges, &followers, PLANE);
        let mut monitor = RigidityMonitor::new(n, &followers, PLANE);
        let sparse = monitor.evaluate(&positions, &edges);
        let mut eigenvalues: Vec<f64> = follower_block(&bearing_laplacian(&positions, &edges, PLANE), &followers, PLANE)
            .symmetric_eigenvalues().iter().copied().collect();
        eigenvalues.sort_by(f64::total_cmp);
        let (lambda_min, lambda_max) = (eigenvalues[0], eigenvalues[eigenvalues.len() - 1]);
        let second = eigenvalues.get(1).copied().unwrap_or(lambda_min);
        let clearly_rigid = lambda_min > 1e-6 * lambda_max;
        let clearly_singular = lambda_min < 1e-12 * lambda_max.max(1e-300);
        if clearly_rigid {
            prop_assert!(!sparse.lost && !dense.numerically_singular);
            prop_assert!((sparse.log10_det - dense.log10_abs).abs() < 1e-8 * (1.0 + dense.log10_abs.abs()),
                "log10 det {} against {}", sparse.log10_det, dense.log10_abs);
            // Inverse iteration converges as (lambda_1 / lambda_2)^k: to 1e-6 when the two
            // smallest are apart; when they nearly coincide it may stop between them, never
            // below the smallest (a Rayleigh quotient).
            prop_assert!(sparse.min_eigenvalue >= lambda_min * (1.0 - 1e-9),
                "lambda_min {} below {}", sparse.min_eigenvalue, lambda_min);
            if second > 1.05 * lambda_min {
                prop_assert!((sparse.min_eigenvalue - lambda_min).abs() <= 1e-6 * lambda_min,
                    "lambda_min {} against {} (next {})", sparse.min_eigenvalue, lambda_min, second);
            } else {
                prop_assert!(sparse.min_eigenvalue <= second * (1.0 + 1e-3),
                    "lambda_min {} against {} and {}", sparse.min_eigenvalue, lambda_min, second);
            }
            prop_assert!(sparse.max_eigenvalue_bound >= lambda_max * (1.0 - 1e-12));
            // The rank check alone factorizes the same matrix.
            let det_only = RigidityMonitor::new(n, &followers, PLANE).log10_det(&positions, &edges);
            prop_assert_eq!(det_only.to_bits(), sparse.log10_det.to_bits());
        }
        if clearly_singular {
            prop_assert!(sparse.lost, "lambda_min {lambda_min}: {sparse:?}");
            prop_assert!(dense.numerically_singular);
        }
    }

    #[test]
    fn a_graph_the_construction_order_certifies_is_rigid(
        agents in prop::collection::vec(
            ((-5.0f64..5.0, -5.0f64..5.0), prop::collection::vec(0usize..1000, 2..4)),
            1..60,
        ),
        lonely in prop::option::of(2usize..62),
    ) {
        // Agent k at a random (generic) place, linked to two or three random earlier agents,
        // but a `lonely` one to one or two that may coincide: certified when every follower got
        // two distinct ones.
        let mut positions = vec![p2(0.0, 0.0), p2(1.0, 0.3)];
        let mut edges = vec![(0, 1)];
        for (k, ((x, y), links)) in agents.iter().enumerate() {
            let k = k + 2;
            positions.push(p2(*x, *y));
            // The first two distinct, unless the case asks for a lonely follower.
            let first = links[0] % k;
            let second = (first + 1 + links[1] % (k - 1)) % k;
            let mut earlier = vec![first];
            if lonely != Some(k) {
                earlier.push(second);
            }
            earlier.extend(links[2..].iter().map(|l| l % k));
            earlier.sort_unstable();
            earlier.dedup();
            edges.extend(earlier.into_iter().map(|j| (j, k)));
        }
        let n = positions.len();
        let levels: Vec<Option<u32>> = (0..n).map(|k| (k >= 2).then_some(k as u32)).collect();
        let followers: Vec<usize> = (2..n).collect();
        let certified = ConstructionOrder::new(&levels).certifies(&edges);
        let b = follower_block(&bearing_laplacian(&positions, &edges, PLANE), &followers, PLANE);
        let eigenvalues = b.symmetric_eigenvalues();
        let lambda_max = eigenvalues.iter().copied().fold(0.0, f64::max);
        let lambda_min = eigenvalues.iter().copied().fold(f64::INFINITY, f64::min);
        if lonely.is_none_or(|k| k >= n) {
            prop_assert!(certified);
        }
        prop_assume!(certified, "a follower with one earlier agent only");
        prop_assert!(lambda_min > 1e-12 * lambda_max, "certified, but lambda_min {lambda_min} of {lambda_max}");
    }
}

#[test]
fn the_symbolic_analysis_is_reused_while_the_topology_holds() {
    let positions = grown(&[
        (0, 1, 1.0),
        (1, 2, 1.2),
        (2, 3, 0.9),
        (0, 3, 1.4),
        (3, 4, 1.1),
    ]);
    let n = positions.len();
    let followers: Vec<usize> = (2..n).collect();
    let edges = SensingRange::new(1.5).edges(&positions);
    let mut monitor = RigidityMonitor::new(n, &followers, PLANE);
    let first = monitor.evaluate(&positions, &edges);
    // The same graph, every agent moved a little: same pattern, new values.
    let moved: Vec<Vec3> = positions.iter().map(|p| p * 1.01 + p2(0.3, -0.2)).collect();
    let second = monitor.evaluate(&moved, &edges);
    assert_eq!((monitor.analyses, monitor.reuses), (1, 1));
    assert!(
        (first.log10_det - second.log10_det).abs() < 1e-9,
        "bearings kept under scaling"
    );
    // A link between two followers that goes down keeps its place in the pattern (as zeros):
    // still one analysis, and the values are those of the smaller graph.
    let fewer: Vec<_> = edges.iter().copied().filter(|&(i, _)| i < 2).collect();
    assert!(fewer.len() < edges.len());
    let down = monitor.evaluate(&positions, &fewer);
    assert_eq!(monitor.analyses, 1);
    let mut fresh = RigidityMonitor::new(n, &followers, PLANE);
    let expected = fresh.evaluate(&positions, &fewer);
    assert!(
        (down.log10_det - expected.log10_det).abs() < 1e-12,
        "{down:?} {expected:?}"
    );
    assert!(
        (down.min_eigenvalue - expected.min_eigenvalue).abs()
            < 1e-9 * expected.min_eigenvalue.abs().max(1e-12)
    );
    // Back up: covered, no new analysis.
    monitor.evaluate(&positions, &edges);
    assert_eq!(monitor.analyses, 1);
}

#[test]
fn a_follower_with_one_bearing_is_singular_and_no_follower_is_rigid() {
    let positions = [p2(0.0, 0.0), p2(1.0, 0.0), p2(0.5, 1.0)];
    let mut monitor = RigidityMonitor::new(3, &[2], PLANE);
    let r = monitor.evaluate(&positions, &[(0, 2)]);
    assert!(
        r.lost && r.log10_det == f64::NEG_INFINITY && r.min_eigenvalue == 0.0,
        "{r:?}"
    );
    let r = monitor.evaluate(&positions, &[(0, 2), (1, 2)]);
    assert!(!r.lost, "{r:?}");
    // det of two projections is sin^2 of the angle between the bearings.
    let (g1, g2) = (
        positions[2].normalize(),
        (positions[2] - positions[1]).normalize(),
    );
    let sin2 = (g1.x * g2.y - g1.y * g2.x).powi(2);
    assert!((r.log10_det - sin2.log10()).abs() < 1e-12);
    assert_eq!(monitor.log10_det(&positions, &[(0, 2)]), f64::NEG_INFINITY);
    assert!((monitor.log10_det(&positions, &[(0, 2), (1, 2)]) - sin2.log10()).abs() < 1e-12);
    let mut none = RigidityMonitor::new(2, &[], PLANE);
    assert!(!none.evaluate(&positions[..2], &[(0, 1)]).lost);
}

/// faer's supernodal factorization (what it picks for large, dense-enough patterns): the pivots
/// are read from supernodes there, and must give what the dense LU and eigenvalues give.
#[test]
fn the_supernodal_path_agrees_with_dense_too() {
    // A triangular lattice, 20 x 15, spacing 1 m, slightly perturbed: rigid.
    let positions: Vec<Vec3> = (0..300)
        .map(|k| {
            let (r, c) = ((k / 20) as f64, (k % 20) as f64);
            let wobble = ((k * 37 % 101) as f64 / 101.0 - 0.5) * 0.1;
            p2(c + 0.5 * (r % 2.0) + wobble, r * 0.866 - wobble)
        })
        .collect();
    let n = positions.len();
    let edges = SensingRange::new(1.9).edges(&positions);
    let followers: Vec<usize> = (2..n).collect();
    let mut monitor = RigidityMonitor::new(n, &followers, PLANE);
    monitor.factorization = SupernodalThreshold::FORCE_SUPERNODAL;
    let sparse = monitor.evaluate(&positions, &edges);
    let supernodal = matches!(
        monitor.symbolic.as_ref().map(|s| s.raw()),
        Some(SymbolicCholeskyRaw::Supernodal(_))
    );
    assert!(
        supernodal,
        "faer chose the simplicial factorization for {n} agents"
    );
    let dense = follower_determinant(&positions, &edges, &followers, PLANE);
    let lambda_min = dense_min_eigenvalue(&positions, &edges, &followers);
    assert!(
        !sparse.lost && !dense.numerically_singular,
        "{sparse:?} {dense:?} lambda_min {lambda_min}"
    );
    assert!((sparse.log10_det - dense.log10_abs).abs() < 1e-8 * dense.log10_abs.abs().max(1.0));
    assert!(
        (sparse.min_eigenvalue - lambda_min).abs() <= 1e-6 * lambda_min,
        "{} {lambda_min}",
        sparse.min_eigenvalue
    );
}

proptest! {
    /// In space the sparse monitor agrees with the dense `B_ff` of size `3F` too: a formation
    /// grown in 3-D, each agent on two bearings to earlier ones, plus every pair within range.
    #[test]
    fn in_space_the_monitor_matches_the_dense_determinant(
        steps in proptest::collection::vec((0usize..50, 0usize..50, -1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0), 2..25),
    ) {
        let space = Dimension::Space;
        let mut positions = vec![Vec3::zeros(), Vec3::new(1.0, 0.2, -0.1)];
        let mut edges = vec![(0, 1)];
        for (a, b, x, y, z) in steps {
            let k = positions.len();
            let (a, b) = (a % k, b % k);
            let b = if a == b { (a + 1) % k } else { b };
            let mid = (positions[a] + positions[b]) / 2.0;
            positions.push(mid + Vec3::new(x, y, z).normalize() * 0.8);
            edges.push((a.min(k), k));
            edges.push((b.min(k), k));
        }
        let n = positions.len();
        let mut all = SensingRange::new(1.2).edges(&positions);
        all.extend_from_slice(&edges);
        all.iter_mut().for_each(|e| *e = (e.0.min(e.1), e.0.max(e.1)));
        all.sort_unstable();
        all.dedup();
        let followers: Vec<usize> = (2..n).collect();
        let dense = follower_determinant(&positions, &all, &followers, space);
        prop_assume!(!dense.numerically_singular);
        let sparse = RigidityMonitor::new(n, &followers, space).evaluate(&positions, &all);
        prop_assert!(!sparse.lost);
        prop_assert!((sparse.log10_det - dense.log10_abs).abs() < 1e-8 * (1.0 + dense.log10_abs.abs()),
            "{} vs {}", sparse.log10_det, dense.log10_abs);
    }
}
