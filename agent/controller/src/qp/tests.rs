use super::*;
use proptest::prelude::*;

fn problem(u: (f64, f64), a: (f64, f64), c: f64, bound: Option<f64>) -> QpProblem {
    QpProblem {
        nominal: Vec2::new(u.0, u.1),
        constraint: HalfSpace {
            normal: Vec2::new(a.0, a.1),
            offset: c,
        },
        bounds: bound.map(|m| InputBox {
            lower: Vec2::new(-m, -m),
            upper: Vec2::new(m, 0.5 * m),
        }),
    }
}

/// KKT conditions of `min 1/2|q - u|^2, a.q >= c, lo <= q <= hi` at `q`, to `tol`.
fn assert_kkt(p: &QpProblem, q: Vec2, tol: f64) {
    let a = p.constraint.normal;
    let c = p.constraint.offset;
    let slack = a.dot(&q) - c;
    assert!(slack >= -tol, "infeasible: slack {slack}");
    let free = |k: usize| {
        p.bounds
            .is_none_or(|b| q[k] > b.lower[k] + tol && q[k] < b.upper[k] - tol)
    };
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
        } else if let Some(b) = p.bounds {
            let at_upper = (q[k] - b.upper[k]).abs() <= tol;
            assert!(
                if at_upper { g <= tol } else { g >= -tol },
                "bound multiplier sign in {k}: {g}"
            );
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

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
        let mut clarabel = ClarabelQp::new(false).unwrap();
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
        prop_assume!(p.constraint.normal.dot(&best_in_box(&p.constraint, p.bounds.as_ref().unwrap())) > c + 1e-3);
        let exact = ProjectionSolver.solve(&p);
        prop_assert!(exact.converged());
        assert_kkt(&p, exact.input, 1e-9);
        let mut clarabel = ClarabelQp::new(true).unwrap();
        let got = clarabel.solve(&p);
        prop_assert!(got.converged());
        prop_assert!((got.input - exact.input).norm() < 1e-6, "{:?} vs {:?}", got.input, exact.input);
    }
}

#[test]
fn one_clarabel_instance_serves_many_problems() {
    // Reuse through the data-update API must not carry state from one problem to the next.
    let mut solver = ClarabelQp::new(false).unwrap();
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
    let got = ClarabelQp::new(false).unwrap().solve(&p);
    assert!((got.input - Vec2::new(1.0, 1.0)).norm() < 1e-7);
}

#[test]
fn infeasible_box_is_detected_before_solving() {
    let p = problem((0.0, 0.0), (1.0, 1.0), 10.0, Some(1.0));
    assert!(!is_feasible(&p.constraint, p.bounds.as_ref()));
    let b = p.bounds.unwrap();
    assert_eq!(best_in_box(&p.constraint, &b), Vec2::new(1.0, 0.5));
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
    let got = ClarabelQp::new(true).unwrap().solve(&p);
    assert!(got.converged());
    assert!((got.input - exact.input).norm() < 1e-6);
}
