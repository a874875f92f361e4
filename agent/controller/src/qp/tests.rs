use super::*;
use proptest::prelude::*;
use swarm_types::Vec2;

fn problem(u: (f64, f64), a: (f64, f64), c: f64, bound: Option<f64>) -> QpProblem<2> {
    QpProblem {
        nominal: Vec2::new(u.0, u.1),
        constraint: HalfSpace {
            normal: Vec2::new(a.0, a.1),
            offset: c,
        },
        bounds: bound.map(|m| {
            InputLimit::Box(InputBox {
                lower: Vec2::new(-m, -m),
                upper: Vec2::new(m, 0.5 * m),
            })
        }),
    }
}

fn in_ball_problem(u: (f64, f64), a: (f64, f64), c: f64, r: f64) -> QpProblem<2> {
    QpProblem {
        bounds: Some(InputLimit::Norm { radius: r }),
        ..problem(u, a, c, None)
    }
}

fn the_box(p: &QpProblem<2>) -> Option<InputBox<2>> {
    match p.bounds {
        Some(InputLimit::Box(b)) => Some(b),
        _ => None,
    }
}

/// KKT conditions of `min 1/2|q - u|^2, a.q >= c, lo <= q <= hi` at `q`, to `tol`.
fn assert_kkt(p: &QpProblem<2>, q: Vec2, tol: f64) {
    let a = p.constraint.normal;
    let c = p.constraint.offset;
    let slack = a.dot(&q) - c;
    assert!(slack >= -tol, "infeasible: slack {slack}");
    let bounds = the_box(p);
    let free = |k: usize| bounds.is_none_or(|b| q[k] > b.lower[k] + tol && q[k] < b.upper[k] - tol);
    // The multiplier of the half-space, from a free component with a_k != 0 (or 0).
    let lambda = (0..2)
        .find(|&k| free(k) && a[k].abs() > 1e-3)
        .map(|k| (q[k] - p.nominal[k]) / a[k])
        .unwrap_or(0.0);
    assert!(lambda >= -tol, "negative multiplier {lambda}");
    assert!(
        (lambda * slack).abs() < tol * (1.0 + lambda),
        "complementarity {lambda} * {slack}"
    );
    for k in 0..2 {
        let g = q[k] - p.nominal[k] - lambda * a[k];
        if free(k) {
            assert!(g.abs() < tol * (1.0 + lambda), "stationarity in {k}: {g}");
        } else if let Some(b) = bounds {
            let at_upper = (q[k] - b.upper[k]).abs() <= tol;
            assert!(
                if at_upper { g <= tol } else { g >= -tol },
                "bound multiplier sign in {k}: {g}"
            );
        }
    }
}

/// KKT conditions of `min 1/2|q - u|^2, a.q >= c, |q| <= r` at `q`, to `tol`:
/// `q - u = l a - m q` with `l, m >= 0`, each zero unless its constraint binds.
fn assert_ball_kkt(p: &QpProblem<2>, q: Vec2, r: f64, tol: f64) {
    let (a, c) = (p.constraint.normal, p.constraint.offset);
    let slack = a.dot(&q) - c;
    assert!(slack >= -tol, "infeasible: slack {slack}");
    assert!(q.norm() <= r + tol, "outside the ball: {}", q.norm());
    // Solve q - u = l a - m q for (l, m): two equations, two unknowns.
    let g = q - p.nominal;
    let det = a.x * (-q.y) - (-q.x) * a.y;
    let (l, m) = if det.abs() > 1e-9 {
        (
            (g.x * (-q.y) - (-q.x) * g.y) / det,
            (a.x * g.y - g.x * a.y) / det,
        )
    } else if slack.abs() <= tol {
        // a parallel to q: attribute the step to the half-space.
        (g.dot(&a) / a.dot(&a), 0.0)
    } else {
        (0.0, -g.dot(&q) / q.norm_squared().max(1e-300))
    };
    assert!(l >= -tol && m >= -tol, "multipliers {l}, {m}");
    assert!(
        (l * slack).abs() < tol * (1.0 + l),
        "half-space complementarity"
    );
    assert!(
        (m * (q.norm() - r)).abs() < tol * (1.0 + m),
        "ball complementarity"
    );
    let residual = g - a * l + q * m;
    assert!(
        residual.norm() < tol * (1.0 + l + m),
        "stationarity {residual}"
    );
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    #[test]
    fn in_a_ball_clarabel_agrees_with_the_exact_projection(
        u in (-4.0f64..4.0, -4.0f64..4.0),
        a in (-2.0f64..2.0, -2.0f64..2.0),
        c in -3.0f64..3.0,
        r in 0.5f64..3.0,
    ) {
        let p = in_ball_problem(u, a, c, r);
        prop_assume!(p.constraint.normal.norm() > 1e-2);
        prop_assume!(is_feasible(&p.constraint, p.bounds.as_ref()));
        // Strictly feasible, so the solver is asked a well-posed question.
        prop_assume!(r * p.constraint.normal.norm() > c + 1e-3);
        let exact = ProjectionSolver.solve(&p);
        prop_assert!(exact.converged());
        assert_ball_kkt(&p, exact.input, r, 1e-9);
        let mut clarabel = ClarabelQp::new(Some(LimitKind::Norm)).unwrap();
        let got = clarabel.solve(&p);
        prop_assert!(got.converged());
        // The interior point stops short of the cone's boundary by up to ~5e-6 here.
        prop_assert!((got.input - exact.input).norm() < 1e-5, "{:?} vs {:?}", got.input, exact.input);
    }

    #[test]
    fn clarabel_agrees_with_the_exact_projection(
        u in (-3.0f64..3.0, -3.0f64..3.0),
        a in (-2.0f64..2.0, -2.0f64..2.0),
        c in -3.0f64..3.0,
    ) {
        let p = problem(u, a, c, None);
        prop_assume!(p.constraint.normal.norm() > 1e-2);
        let exact = ProjectionSolver.solve(&p);
        assert_kkt(&p, exact.input, 1e-9);
        let mut clarabel = ClarabelQp::new(None).unwrap();
        let got = clarabel.solve(&p);
        prop_assert!(got.converged());
        prop_assert!((got.input - exact.input).norm() < 1e-6, "{:?} vs {:?}", got.input, exact.input);
    }

    #[test]
    fn with_bounds_clarabel_agrees_with_the_exact_projection(
        u in (-3.0f64..3.0, -3.0f64..3.0),
        a in (-2.0f64..2.0, -2.0f64..2.0),
        c in -3.0f64..3.0,
        m in 0.5f64..3.0,
    ) {
        let p = problem(u, a, c, Some(m));
        prop_assume!(p.constraint.normal.norm() > 1e-2);
        prop_assume!(is_feasible(&p.constraint, p.bounds.as_ref()));
        // Strictly feasible, so the solver is asked a well-posed question.
        prop_assume!(p.constraint.normal.dot(&best_in_bounds(&p.constraint, p.bounds.as_ref().unwrap(), p.nominal)) > c + 1e-3);
        let exact = ProjectionSolver.solve(&p);
        prop_assert!(exact.converged());
        assert_kkt(&p, exact.input, 1e-9);
        let mut clarabel = ClarabelQp::new(Some(LimitKind::Box)).unwrap();
        let got = clarabel.solve(&p);
        prop_assert!(got.converged());
        prop_assert!((got.input - exact.input).norm() < 1e-6, "{:?} vs {:?}", got.input, exact.input);
    }
}

#[test]
fn one_clarabel_instance_serves_many_problems() {
    // Reuse through the data-update API must not carry state from one problem to the next.
    let mut solver = ClarabelQp::new(None).unwrap();
    for k in 0..200 {
        let f = k as f64 * 0.37;
        let p = problem(
            (f.sin() * 2.0, f.cos()),
            ((1.3 * f).cos(), (0.7 * f).sin() + 0.2),
            (2.1 * f).sin(),
            None,
        );
        let exact = ProjectionSolver.solve(&p);
        let got = solver.solve(&p);
        assert!((got.input - exact.input).norm() < 1e-6, "problem {k}");
    }
}

#[test]
fn inactive_constraint_returns_the_nominal_input() {
    let p = problem((1.0, 1.0), (1.0, 0.0), 0.5, None);
    assert_eq!(ProjectionSolver.solve(&p).input, Vec2::new(1.0, 1.0));
    let got = ClarabelQp::new(None).unwrap().solve(&p);
    assert!((got.input - Vec2::new(1.0, 1.0)).norm() < 1e-7);
}

#[test]
fn infeasible_box_is_detected_before_solving() {
    let p = problem((0.0, 0.0), (1.0, 1.0), 10.0, Some(1.0));
    assert!(!is_feasible(&p.constraint, p.bounds.as_ref()));
    let b = p.bounds.unwrap();
    assert_eq!(
        best_in_bounds(&p.constraint, &b, p.nominal),
        Vec2::new(1.0, 0.5)
    );
    let p = in_ball_problem((0.0, 0.0), (1.0, 1.0), 10.0, 1.0);
    assert!(!is_feasible(&p.constraint, p.bounds.as_ref()));
    let best = best_in_bounds(&p.constraint, &p.bounds.unwrap(), p.nominal);
    assert!((best - Vec2::new(1.0, 1.0) / 2f64.sqrt()).norm() < 1e-15);
}

#[test]
fn each_case_of_the_ball_is_the_closed_form() {
    // The nominal input meets both: it stays.
    let p = in_ball_problem((0.5, 0.0), (1.0, 0.0), 0.2, 1.0);
    assert_eq!(ProjectionSolver.solve(&p).input, Vec2::new(0.5, 0.0));
    // Too long, and its radial projection meets the half-space: the ball alone binds.
    let p = in_ball_problem((3.0, 4.0), (1.0, 0.0), 0.2, 1.0);
    assert!((ProjectionSolver.solve(&p).input - Vec2::new(0.6, 0.8)).norm() < 1e-15);
    // Short of the half-space, with room in the ball: the half-space alone binds.
    let p = in_ball_problem((0.0, 0.3), (1.0, 0.0), 0.5, 1.0);
    assert!((ProjectionSolver.solve(&p).input - Vec2::new(0.5, 0.3)).norm() < 1e-15);
    // Both bind: on the line x = 0.8, the circle's point on the side of u, (0.8, +-0.6).
    let p = in_ball_problem((0.0, 2.0), (1.0, 0.0), 0.8, 1.0);
    assert!((ProjectionSolver.solve(&p).input - Vec2::new(0.8, 0.6)).norm() < 1e-15);
    let p = in_ball_problem((0.0, -2.0), (1.0, 0.0), 0.8, 1.0);
    assert!((ProjectionSolver.solve(&p).input - Vec2::new(0.8, -0.6)).norm() < 1e-15);
}

#[test]
fn a_clarabel_built_for_one_shape_refuses_another() {
    let boxed = problem((0.0, 0.0), (1.0, 0.0), 0.5, Some(1.0));
    let got = ClarabelQp::new(Some(LimitKind::Norm))
        .unwrap()
        .solve(&boxed);
    assert_eq!(got.status, QpStatus::DataRejected);
    let ball = in_ball_problem((0.0, 0.0), (1.0, 0.0), 0.5, 1.0);
    let got = ClarabelQp::new(None).unwrap().solve(&ball);
    assert_eq!(got.status, QpStatus::DataRejected);
}

/// Clarabel 0.11.1 jams on this box problem with its default step fraction (0.99): it
/// stops at MaxIterations at a point 0.1 off the optimum (the Python build does the same).
#[test]
fn box_problem_that_jams_clarabel_at_default_step_fraction() {
    let p = problem(
        (1.7734285211170526, -1.1018061395795415),
        (0.1268322944283431, 1.0497510117544642),
        1.3667850646951476,
        Some(2.142264726635516),
    );
    let exact = ProjectionSolver.solve(&p);
    let got = ClarabelQp::new(Some(LimitKind::Box)).unwrap().solve(&p);
    assert!(got.converged());
    assert!((got.input - exact.input).norm() < 1e-6);
}

fn space_problem(
    u: (f64, f64, f64),
    a: (f64, f64, f64),
    c: f64,
    bounds: Option<InputLimit<3>>,
) -> QpProblem<3> {
    use swarm_types::Vec3;
    QpProblem {
        nominal: Vec3::new(u.0, u.1, u.2),
        constraint: HalfSpace {
            normal: Vec3::new(a.0, a.1, a.2),
            offset: c,
        },
        bounds,
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(1000))]

    /// In space, for each shape of bounds (none, a box, a ball), the exact minimiser is
    /// feasible and Clarabel, an independent interior-point method, finds the same point.
    #[test]
    fn in_space_clarabel_agrees_with_the_exact_projection(
        u in (-3.0f64..3.0, -3.0f64..3.0, -3.0f64..3.0),
        a in (-2.0f64..2.0, -2.0f64..2.0, -2.0f64..2.0),
        c in -3.0f64..3.0,
        m in 0.5f64..3.0,
        shape in 0usize..4,
        tilt in 10.0f64..60.0,
    ) {
        use swarm_types::Vec3;
        use swarm_types::bounds::ThrustLimit;
        use swarm_types::config::QuadrotorBounds;
        let bounds = match shape {
            0 => None,
            1 => Some(InputLimit::Box(InputBox { lower: Vec3::new(-m, -m, -0.5 * m), upper: Vec3::new(m, 0.5 * m, m) })),
            2 => Some(InputLimit::Norm { radius: m }),
            // A 32 g vehicle with 1.1 to 4 times its weight of thrust.
            _ => Some(InputLimit::Thrust(ThrustLimit::new(&QuadrotorBounds {
                mass: 0.032,
                max_thrust: 0.032 * 9.81 * (1.1 + m),
                min_thrust: 0.05,
                max_tilt_deg: tilt,
            }))),
        };
        let p = space_problem(u, a, c, bounds);
        prop_assume!(p.constraint.normal.norm() > 1e-2);
        prop_assume!(is_feasible(&p.constraint, p.bounds.as_ref()));
        let best = p.bounds.map_or(f64::INFINITY, |b| {
            p.constraint.normal.dot(&best_in_bounds(&p.constraint, &b, p.nominal))
        });
        prop_assume!(best > c + 1e-3);
        let exact = ProjectionSolver.solve(&p);
        prop_assert!(exact.converged());
        prop_assert!(p.constraint.normal.dot(&exact.input) >= c - 1e-9);
        prop_assert!(p.bounds.is_none_or(|b| b.admits(exact.input)));
        let mut clarabel = ClarabelQp::<3>::new(p.bounds.map(|b| b.kind())).unwrap();
        let got = clarabel.solve(&p);
        prop_assert!(got.converged());
        // On a cone Clarabel stops at AlmostSolved now and then (clarabel_qp.rs): about one
        // instance in 10^5 lands 1e-5 to 3e-5 off (one is in the regression file).
        let tol = if shape >= 2 { 5e-5 } else { 1e-6 };
        prop_assert!((got.input - exact.input).norm() < tol, "{:?} vs {:?}", got.input, exact.input);
        // Nothing feasible is nearer the nominal input: the exact answer is the minimiser.
        prop_assert!((exact.input - p.nominal).norm() <= (got.input - p.nominal).norm() + tol);
    }
}
