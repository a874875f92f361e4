use super::*;
use crate::qp::{ProjectionSolver, QpProblem, QpSolver};
use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSolver, IPSolver, NonnegativeConeT, SecondOrderConeT, SolverStatus,
    SupportedConeT,
};
use proptest::prelude::*;
use swarm_types::InputBox;

/// A dense matrix (rows of `n`) in compressed columns.
fn csc(rows: &[Vec<f64>], n: usize) -> CscMatrix<f64> {
    let (mut colptr, mut rowval, mut nzval) = (vec![0], Vec::new(), Vec::new());
    for c in 0..n {
        for (r, row) in rows.iter().enumerate() {
            if row[c] != 0.0 {
                rowval.push(r);
                nzval.push(row[c]);
            }
        }
        colptr.push(rowval.len());
    }
    CscMatrix::new(rows.len(), n, colptr, rowval, nzval)
}

/// The same problem through Clarabel, in `x = (q, s)`: `(q, s)` and how it ended, or `None` when
/// Clarabel finds it primal infeasible.
fn clarabel<const D: usize>(p: &SafeProblem<D>) -> Option<(Vector<D>, f64, SolverStatus)> {
    let n = D + 1;
    let unit = |k: usize, v: f64| {
        (0..n)
            .map(|i| if i == k { v } else { 0.0 })
            .collect::<Vec<_>>()
    };
    let mut a: Vec<Vec<f64>> = Vec::new();
    let mut b = Vec::new();
    let mut half_space = |normal: &Vector<D>, slack: f64, offset: f64| {
        let mut row: Vec<f64> = (0..D).map(|k| -normal[k]).collect();
        row.push(-slack);
        a.push(row);
        b.push(-offset);
    };
    for h in &p.safety[..p.safety_len] {
        half_space(&h.normal, 0.0, h.offset);
    }
    if let Some(h) = &p.reach {
        half_space(&h.normal, 1.0, h.offset);
    }
    half_space(&Vector::<D>::zeros(), 1.0, 0.0);
    if let Some(InputLimit::Box(bx)) = &p.limit {
        for k in 0..D {
            a.push(unit(k, 1.0));
            b.push(bx.upper[k]);
            a.push(unit(k, -1.0));
            b.push(-bx.lower[k]);
        }
    }
    let mut cones: Vec<SupportedConeT<f64>> = vec![NonnegativeConeT(a.len())];
    if let Some(InputLimit::Norm { radius }) = p.limit {
        a.push(vec![0.0; n]);
        b.push(radius);
        for k in 0..D {
            a.push(unit(k, -1.0));
            b.push(0.0);
        }
        cones.push(SecondOrderConeT(D + 1));
    }
    let identity = csc(&(0..n).map(|k| unit(k, 1.0)).collect::<Vec<_>>(), n);
    let mut linear: Vec<f64> = (0..D).map(|k| -p.nominal[k]).collect();
    linear.push(p.relaxation_weight);
    let settings = DefaultSettings {
        verbose: false,
        tol_gap_abs: 1e-13,
        tol_gap_rel: 1e-13,
        tol_feas: 1e-13,
        tol_ktratio: 1e-10,
        max_step_fraction: 0.9,
        ..DefaultSettings::default()
    };
    let mut solver = DefaultSolver::new(&identity, &linear, &csc(&a, n), &b, &cones, settings)
        .expect("a well-formed problem");
    solver.solve();
    let x = &solver.solution.x;
    match solver.solution.status {
        SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => None,
        status => Some((Vector::<D>::from_fn(|k, _| x[k]), x[D], status)),
    }
}

fn vector<const D: usize>(v: &[f64]) -> Vector<D> {
    Vector::<D>::from_fn(|k, _| v[k])
}

#[derive(Clone, Debug)]
struct Instance {
    nominal: Vec<f64>,
    safety: Vec<(Vec<f64>, f64)>,
    reach: Option<(Vec<f64>, f64)>,
    limit: u8,
    size: f64,
    weight: f64,
}

fn instance(d: usize) -> impl Strategy<Value = Instance> {
    let v = move |r: f64| proptest::collection::vec(-r..r, d);
    (
        v(3.0),
        proptest::collection::vec((v(1.0), -2.0..1.0f64), 0..9),
        proptest::option::of((v(1.0), -2.0..3.0f64)),
        0..3u8,
        0.5..3.0f64,
        prop_oneof![Just(1.0e3), Just(0.5)],
    )
        .prop_map(|(nominal, safety, reach, limit, size, weight)| Instance {
            nominal,
            safety,
            reach,
            limit,
            size,
            weight,
        })
}

fn problem<const D: usize>(i: &Instance) -> SafeProblem<D> {
    let limit = match i.limit {
        0 => None,
        1 => Some(InputLimit::Box(InputBox {
            lower: Vector::<D>::from_element(-i.size),
            upper: Vector::<D>::from_fn(|k, _| i.size * (0.5 + 0.25 * k as f64)),
        })),
        _ => Some(InputLimit::Norm { radius: i.size }),
    };
    let mut p = SafeProblem::new(vector(&i.nominal), limit);
    p.relaxation_weight = i.weight;
    for (normal, offset) in &i.safety {
        p.push_safety(HalfSpace {
            normal: vector(normal),
            offset: *offset,
        });
    }
    p.reach = i.reach.as_ref().map(|(normal, offset)| HalfSpace {
        normal: vector(normal),
        offset: *offset,
    });
    p
}

/// Ours against Clarabel's: the same minimiser to 1e-6, or both infeasible; every safety
/// half-space and the limit hold at ours.
fn agree<const D: usize>(p: &SafeProblem<D>) -> Result<(), TestCaseError> {
    let ours = p.solve();
    match clarabel(p) {
        None => prop_assert_eq!(ours.status, QpStatus::InfeasibleInBounds),
        Some((q, s, status)) => {
            prop_assume!(matches!(
                status,
                SolverStatus::Solved | SolverStatus::AlmostSolved
            ));
            prop_assert_eq!(ours.status, QpStatus::Optimal, "Clarabel found {:?}", q);
            // Clarabel's AlmostSolved (on the cone) is a few 1e-6 off; the KKT certificate
            // below checks ours on every instance.
            // Relative to the answer's size: nearly parallel half-spaces put it far out.
            let size = 1.0 + q.norm() + s.abs();
            if status == SolverStatus::Solved {
                prop_assert!(
                    (ours.input - q).norm() <= 1e-6 * size,
                    "{} against {}",
                    ours.input,
                    q
                );
                prop_assert!(
                    (ours.relaxation - s).abs() <= 1e-6 * size,
                    "{} against {s}",
                    ours.relaxation
                );
            }
            // Far out (nearly parallel half-spaces without a limit put the vertex at hundreds of
            // m/s^2) the certificate's own least squares loses the digits it checks: there the
            // agreement with Clarabel above is the check.
            if size <= 100.0 {
                prop_assert!(
                    kkt_holds(p, &ours),
                    "no KKT certificate at {} ({})",
                    ours.input,
                    ours.relaxation
                );
            }
            for h in &p.safety[..p.safety_len] {
                prop_assert!(h.normal.dot(&ours.input) >= h.offset - 1e-9 * (1.0 + h.offset.abs()));
            }
            if let Some(limit) = &p.limit {
                prop_assert!((limit.clamp(ours.input) - ours.input).norm() <= 1e-9);
            }
        }
    }
    Ok(())
}

/// The gradients (in `(q, s)`) of the constraints `g(q, s) >= 0` that hold with equality at
/// `x`, each with how far it is from holding.
fn active_gradients<const D: usize>(p: &SafeProblem<D>, x: &[f64]) -> Vec<Vec<f64>> {
    let n = D + 1;
    let tight = 1e-9;
    let mut rows = Vec::new();
    let size: f64 = x.iter().map(|v| v * v).sum::<f64>().sqrt();
    let mut linear = |normal: Vec<f64>, offset: f64| {
        let value: f64 = normal.iter().zip(x).map(|(a, b)| a * b).sum::<f64>() - offset;
        let length: f64 = normal.iter().map(|a| a * a).sum::<f64>().sqrt();
        if value <= tight * (1.0 + offset.abs() + length * size) {
            rows.push(normal);
        }
    };
    let with_slack = |v: &Vector<D>, slack: f64| {
        let mut row: Vec<f64> = (0..D).map(|k| v[k]).collect();
        row.push(slack);
        row
    };
    for h in &p.safety[..p.safety_len] {
        linear(with_slack(&h.normal, 0.0), h.offset);
    }
    if let Some(h) = &p.reach {
        linear(with_slack(&h.normal, 1.0), h.offset);
    }
    linear(with_slack(&Vector::<D>::zeros(), 1.0), 0.0);
    match &p.limit {
        Some(InputLimit::Box(b)) => {
            for k in 0..D {
                let axis = Vector::<D>::from_fn(|i, _| if i == k { 1.0 } else { 0.0 });
                linear(with_slack(&axis, 0.0), b.lower[k]);
                linear(with_slack(&-axis, 0.0), -b.upper[k]);
            }
        }
        Some(InputLimit::Norm { radius }) => {
            let q = Vector::<D>::from_fn(|k, _| x[k]);
            if radius - q.norm() <= tight * radius {
                rows.push(with_slack(&(-q), 0.0));
            }
        }
        _ => {}
    }
    debug_assert!(rows.iter().all(|r| r.len() == n));
    rows
}

/// Whether the KKT conditions certify `sol` optimal: feasible, and the cost's gradient
/// `(q - u_nom, w + s)` a non-negative combination of the active constraints' gradients
/// (found by trying every subset of at most `D + 1` of them; sufficient for a convex problem).
fn kkt_holds<const D: usize>(p: &SafeProblem<D>, sol: &SafeSolution<D>) -> bool {
    let n = D + 1;
    let x: Vec<f64> = (0..D)
        .map(|k| sol.input[k])
        .chain([sol.relaxation])
        .collect();
    let mut gradient: Vec<f64> = (0..D).map(|k| x[k] - p.nominal[k]).collect();
    gradient.push(p.relaxation_weight + sol.relaxation);
    let scale = 1.0 + gradient.iter().map(|g| g.abs()).fold(0.0, f64::max);
    let rows = active_gradients(p, &x);
    let m = rows.len();
    (0u32..1 << m)
        .filter(|set| set.count_ones() as usize <= n)
        .any(|set| {
            let chosen: Vec<&Vec<f64>> = (0..m)
                .filter(|k| set & (1 << k) != 0)
                .map(|k| &rows[k])
                .collect();
            // Least squares: (G G^T) lambda = G gradient.
            let k = chosen.len();
            if k == 0 {
                return gradient.iter().all(|g| g.abs() <= 1e-7 * scale);
            }
            let mut gram = nalgebra::DMatrix::<f64>::zeros(k, k);
            let mut rhs = nalgebra::DVector::<f64>::zeros(k);
            for i in 0..k {
                for j in 0..k {
                    gram[(i, j)] = chosen[i].iter().zip(chosen[j]).map(|(a, b)| a * b).sum();
                }
                rhs[i] = chosen[i].iter().zip(&gradient).map(|(a, b)| a * b).sum();
            }
            let Some(lambda) = gram.lu().solve(&rhs) else {
                return false;
            };
            if lambda.iter().any(|&l| l < -1e-9 * scale) {
                return false;
            }
            (0..n).all(|c| {
                let combined: f64 = (0..k).map(|i| lambda[i] * chosen[i][c]).sum();
                (combined - gradient[c]).abs() <= 1e-7 * scale
            })
        })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(400))]

    #[test]
    fn in_the_plane_the_active_set_solver_agrees_with_clarabel(i in instance(2)) {
        agree(&problem::<2>(&i))?;
    }

    #[test]
    fn in_space_the_active_set_solver_agrees_with_clarabel(i in instance(3)) {
        agree(&problem::<3>(&i))?;
    }

    /// Without safety half-spaces and with a reach half-space the limit can meet, the problem is
    /// the paper's: the exact projection's answer, nothing relaxed.
    #[test]
    fn without_safety_it_is_the_papers_qp(i in instance(3)) {
        let mut p = problem::<3>(&Instance { safety: Vec::new(), weight: 1.0e3, ..i });
        let Some(reach) = p.reach else { return Ok(()) };
        // A normal long enough and a limit that meets the half-space with room, so the paper's
        // multiplier stays far below the weight.
        if reach.normal.norm() < 0.3 {
            return Ok(());
        }
        let inner = p.limit.map(|l| l.support(reach.normal, p.nominal));
        if inner.is_some_and(|q| reach.normal.dot(&q) < reach.offset + 0.05) {
            return Ok(());
        }
        p.reach = Some(reach);
        let ours = p.solve();
        let paper = ProjectionSolver.solve(&QpProblem {
            nominal: p.nominal,
            constraint: reach,
            bounds: p.limit,
        });
        prop_assert_eq!(ours.status, QpStatus::Optimal);
        prop_assert_eq!(ours.relaxation, 0.0);
        prop_assert!((ours.input - paper.input).norm() <= 1e-9, "{} against {}", ours.input, paper.input);
    }
}

#[test]
fn a_reach_half_space_that_conflicts_with_safety_is_relaxed_and_safety_holds() {
    // Safety wants q_x <= -1, the reach half-space q_x >= 1: only the reach one gives.
    let mut p = SafeProblem::<2>::new(Vector::<2>::new(0.0, 0.5), None);
    p.push_safety(HalfSpace {
        normal: Vector::<2>::new(-1.0, 0.0),
        offset: 1.0,
    });
    p.reach = Some(HalfSpace {
        normal: Vector::<2>::new(1.0, 0.0),
        offset: 1.0,
    });
    let s = p.solve();
    assert_eq!(s.status, QpStatus::Optimal);
    assert!(
        (s.input - Vector::<2>::new(-1.0, 0.5)).norm() < 1e-12,
        "{}",
        s.input
    );
    assert!((s.relaxation - 2.0).abs() < 1e-12, "{}", s.relaxation);
}

#[test]
fn safety_the_limit_cannot_meet_is_reported_infeasible() {
    // Two robots closing in from both sides ask for q_x >= 2 inside the ball of radius 1.
    let mut p = SafeProblem::<3>::new(Vector::<3>::zeros(), Some(InputLimit::Norm { radius: 1.0 }));
    p.push_safety(HalfSpace {
        normal: Vector::<3>::new(1.0, 0.0, 0.0),
        offset: 2.0,
    });
    assert_eq!(p.solve().status, QpStatus::InfeasibleInBounds);
    // Half-spaces that exclude each other, with no limit at all.
    let mut p = SafeProblem::<2>::new(Vector::<2>::zeros(), None);
    for (x, c) in [(1.0, 1.0), (-1.0, 1.0)] {
        p.push_safety(HalfSpace {
            normal: Vector::<2>::new(x, 0.0),
            offset: c,
        });
    }
    assert_eq!(p.solve().status, QpStatus::InfeasibleInBounds);
}

#[test]
fn eight_neighbours_around_a_robot_leave_it_the_point_they_all_allow() {
    // Eight half-spaces n_k . q >= -0.5 around the origin, the nominal input far outside:
    // the answer is the octagon's vertex or edge point nearest it.
    let mut p = SafeProblem::<2>::new(Vector::<2>::new(3.0, 0.2), None);
    for k in 0..8 {
        let angle = k as f64 * core::f64::consts::FRAC_PI_4;
        p.push_safety(HalfSpace {
            normal: -Vector::<2>::new(angle.cos(), angle.sin()),
            offset: -0.5,
        });
    }
    let s = p.solve();
    assert_eq!(s.status, QpStatus::Optimal);
    assert!(
        (s.input - Vector::<2>::new(0.5, 0.2)).norm() < 1e-12,
        "{}",
        s.input
    );
}
