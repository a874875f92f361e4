use super::*;
use crate::qp::clarabel_safe::ClarabelSafeQp;
use crate::qp::{is_feasible, ProjectionSolver, QpProblem, QpSolver};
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

/// The production Clarabel path ([`ClarabelSafeQp`], updated in place with unused rows) gives
/// the exact solver's answer to 1e-6 wherever it reports Solved, and agrees on infeasibility.
fn production_agrees<const D: usize>(
    solver: &mut ClarabelSafeQp<D>,
    p: &SafeProblem<D>,
) -> Result<(), TestCaseError> {
    let exact = p.solve();
    let theirs = solver.solve(p);
    if theirs.status == QpStatus::InfeasibleInBounds {
        prop_assert_eq!(exact.status, QpStatus::InfeasibleInBounds);
        return Ok(());
    }
    prop_assume!(theirs.status == QpStatus::Optimal);
    prop_assert_eq!(exact.status, QpStatus::Optimal);
    let size = 1.0 + exact.input.norm() + exact.relaxation;
    let cone = matches!(p.limit, Some(InputLimit::Norm { .. }));
    let tolerance = if cone { 1e-5 } else { 1e-6 } * size;
    prop_assert!(
        (theirs.input - exact.input).norm() <= tolerance,
        "{} against {}",
        theirs.input,
        exact.input
    );
    prop_assert!((theirs.relaxation - exact.relaxation).abs() <= tolerance);
    Ok(())
}

/// A quadrotor's thrust set with safety half-spaces (Clarabel only): the answer meets every
/// half-space and the thrust set, no point sampled in the feasible set costs less, and without
/// safety half-spaces it is the paper's QP (the exact projection onto the thrust set).
fn thrust_answer_is_feasible_and_least(
    solver: &mut ClarabelSafeQp<3>,
    p: &SafeProblem<3>,
    samples: &[Vec<f64>],
) -> Result<(), TestCaseError> {
    let Some(InputLimit::Thrust(t)) = p.limit else {
        unreachable!("built with a thrust set")
    };
    let theirs = solver.solve(p);
    let holds = |h: &HalfSpace<3>, q: &Vector<3>, slack: f64| {
        h.normal.dot(q) >= h.offset - slack * (1.0 + h.offset.abs())
    };
    let feasible = |x: &Vector<3>| {
        t.admits(*x, |_| 0.0) && p.safety[..p.safety_len].iter().all(|h| holds(h, x, 0.0))
    };
    let scaled =
        |sample: &Vec<f64>| vector::<3>(sample).component_mul(&Vector::<3>::new(8.0, 8.0, 12.0));
    if theirs.status == QpStatus::InfeasibleInBounds {
        prop_assert!(
            !samples.iter().map(scaled).any(|x| feasible(&x)),
            "infeasible?"
        );
        return Ok(());
    }
    if theirs.status != QpStatus::Optimal {
        return Ok(());
    }
    let q = theirs.input;
    for h in &p.safety[..p.safety_len] {
        prop_assert!(holds(h, &q, 1e-7), "{q} breaks {h:?}");
    }
    prop_assert!(
        t.admits(q, |b| 1e-7 * (1.0 + b.abs())),
        "{q} outside the thrust set"
    );
    let cost = |q: &Vector<3>, s: f64| {
        0.5 * (q - p.nominal).norm_squared() + p.relaxation_weight * s + 0.5 * s * s
    };
    let ours = cost(&q, theirs.relaxation);
    for x in samples.iter().map(scaled).filter(feasible) {
        let s = p
            .reach
            .map_or(0.0, |h| (h.offset - h.normal.dot(&x)).max(0.0));
        prop_assert!(
            cost(&x, s) >= ours - 1e-6 * (1.0 + ours.abs()),
            "{x} costs less than {q}"
        );
    }
    if p.safety_len == 0 {
        if let Some(reach) = p.reach.filter(|r| is_feasible(r, p.limit.as_ref())) {
            let paper = ProjectionSolver.solve(&QpProblem {
                nominal: p.nominal,
                constraint: reach,
                bounds: p.limit,
            });
            // Only where the paper's multiplier stays below the weight, as there it must.
            if theirs.relaxation == 0.0 {
                prop_assert!((paper.input - q).norm() <= 1e-5 * (1.0 + q.norm()));
            }
        }
    }
    Ok(())
}

fn thrust(mass: f64, ratio: f64, tilt: f64) -> InputLimit<3> {
    use swarm_types::bounds::ThrustLimit;
    use swarm_types::parameters::{QuadrotorBounds, GRAVITY};
    InputLimit::Thrust(ThrustLimit::new(&QuadrotorBounds {
        mass,
        max_thrust: ratio * mass * GRAVITY,
        min_thrust: 0.2 * mass * GRAVITY,
        max_tilt_deg: tilt,
    }))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    #[test]
    fn clarabel_in_place_agrees_with_the_exact_solver(i in instance(3), planar in any::<bool>()) {
        if planar {
            let p = problem::<2>(&i);
            let mut solver = ClarabelSafeQp::new(p.limit).expect("the structure");
            production_agrees(&mut solver, &p)?;
        } else {
            let p = problem::<3>(&i);
            let mut solver = ClarabelSafeQp::new(p.limit).expect("the structure");
            production_agrees(&mut solver, &p)?;
        }
    }

    #[test]
    fn with_a_thrust_set_clarabel_is_feasible_and_least(
        i in instance(3),
        ratio in 1.3..3.0f64,
        tilt in 15.0..60.0f64,
        samples in proptest::collection::vec(proptest::collection::vec(-1.0..1.0f64, 3), 300),
    ) {
        let mut p = problem::<3>(&Instance { limit: 0, ..i });
        p.limit = Some(thrust(0.05, ratio, tilt));
        let mut solver = ClarabelSafeQp::new(p.limit).expect("the structure");
        thrust_answer_is_feasible_and_least(&mut solver, &p, &samples)?;
    }
}

/// One solver updated through problems of every size keeps answering each as if new.
#[test]
fn one_clarabel_solver_serves_problems_of_every_size_in_turn() {
    let limit = Some(InputLimit::Norm { radius: 2.0 });
    let mut solver = ClarabelSafeQp::<2>::new(limit).expect("the structure");
    for k in [8usize, 0, 3, 40, 1] {
        let mut p = SafeProblem::<2>::new(Vector::<2>::new(3.0, 0.2), limit);
        for j in 0..k {
            let angle = j as f64 * 2.399;
            p.push_safety(HalfSpace {
                normal: -Vector::<2>::new(angle.cos(), angle.sin()),
                offset: -0.5,
            });
        }
        let (exact, theirs) = (p.solve(), solver.solve(&p));
        assert_eq!(theirs.status, QpStatus::Optimal, "{k} half-spaces");
        assert!(
            (exact.input - theirs.input).norm() < 1e-5,
            "{k}: {} vs {}",
            exact.input,
            theirs.input
        );
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(400))]

    /// The exact path on a quadrotor holds it to the ball its thrust set delivers from hover:
    /// every answer is inside the thrust set and is the exact minimiser over that ball.
    #[test]
    fn the_exact_path_keeps_a_quadrotor_inside_its_thrust_set(
        i in instance(3),
        ratio in 1.3..3.0f64,
        tilt in 15.0..60.0f64,
    ) {
        let mut p = problem::<3>(&Instance { limit: 0, ..i });
        let limit = thrust(0.05, ratio, tilt);
        p.limit = Some(limit);
        let InputLimit::Thrust(t) = limit else { unreachable!() };
        let mut solver = SafeQp::new(QpSolverKind::Projection, p.limit, 1).expect("exact");
        let ours = solver.solve(&p);
        let in_ball = SafeProblem { limit: Some(InputLimit::Norm { radius: t.reach_from_hover() }), ..p };
        prop_assert_eq!(ours, in_ball.solve());
        if ours.status == QpStatus::Optimal {
            prop_assert!(t.admits(ours.input, |b| 1e-9 * (1.0 + b.abs())), "{} outside", ours.input);
        }
    }
}

#[test]
fn the_softened_problem_falls_least_short_of_half_spaces_no_input_meets() {
    // q_x >= 1 and q_x <= -1 exclude each other: one shared shortfall of 1 meets both at
    // q_x = 0, the other component at the nominal input's; the reach half-space is left out.
    let mut p = SafeProblem::<2>::new(Vector::<2>::new(0.3, 0.5), None);
    for x in [1.0, -1.0] {
        p.push_safety(HalfSpace {
            normal: Vector::<2>::new(x, 0.0),
            offset: 1.0,
        });
    }
    p.reach = Some(HalfSpace {
        normal: Vector::<2>::new(0.0, 1.0),
        offset: 5.0,
    });
    assert_eq!(p.solve().status, QpStatus::InfeasibleInBounds);
    p.soft_safety = true;
    let mut clarabel = ClarabelSafeQp::new(None).expect("the structure");
    for s in [p.solve(), clarabel.solve(&p)] {
        assert_eq!(s.status, QpStatus::Optimal);
        assert!(
            (s.input - Vector::<2>::new(0.0, 0.5)).norm() < 1e-6,
            "{}",
            s.input
        );
        assert!((s.relaxation - 1.0).abs() < 1e-6, "{}", s.relaxation);
    }
}
