//! One controller step, per QP solver, in the plane and in space: a follower whose reach-CBF
//! is active (every measured step solves the QP), and the QP solve alone.

use criterion::{criterion_group, criterion_main, BatchSize, Criterion};
use formation_controller::cbf::HalfSpace;
use formation_controller::formation_controller;
use formation_controller::qp::clarabel_safe::ClarabelSafeQp;
use formation_controller::qp::safe::SafeProblem;
use formation_controller::qp::{ClarabelQp, ProjectionSolver, QpProblem, QpSolver};
use formation_controller::safety::SafetyFilter;
use std::hint::black_box;
use swarm_model::messages::{Command, Measurement};
use swarm_model::scenario::QpSolverKind;
use swarm_model::scenario::SafetySpec;
use swarm_model::InputBox;
use swarm_model::{InputLimit, LimitKind, Scenario, Vec2, DEFAULT_SCENARIO};
use swarm_world::World;

const AERIAL: &str = include_str!("../scenarios/aerial-case-iii.toml");
const QUADROTORS: &str = include_str!("../scenarios/quadrotor-case-iii.toml");

/// Agent 3 of case (iii) in the plane (`plane`); the same problem with the controller in space
/// (`embedded`: the planar case at z = 0 with `dimension = 3`, so the two differ only by `D`);
/// its aerial version with a ball bound (`space`), and the quadrotor version with its thrust
/// set (`thrust`).
fn follower_step(c: &mut Criterion) {
    use QpSolverKind::{Clarabel, Projection};
    let mut group = c.benchmark_group("follower_step");
    for (name, text, in_space, kind) in [
        ("plane/projection", DEFAULT_SCENARIO, false, Projection),
        ("plane/clarabel", DEFAULT_SCENARIO, false, Clarabel),
        ("embedded/projection", DEFAULT_SCENARIO, true, Projection),
        ("embedded/clarabel", DEFAULT_SCENARIO, true, Clarabel),
        ("space/projection", AERIAL, true, Projection),
        ("space/clarabel", AERIAL, true, Clarabel),
        ("thrust/projection", QUADROTORS, true, Projection),
        ("thrust/clarabel", QUADROTORS, true, Clarabel),
    ] {
        let mut scenario = Scenario::from_toml(text, "bench").unwrap();
        if in_space {
            // Every vector is in space already (z = 0): only the controllers' dimension moves.
            scenario.dimension = swarm_model::Dimension::Space;
        }
        scenario.controller.qp_solver = kind;
        let three = scenario.index_of(3).unwrap();
        let config = scenario.controller_config(three).unwrap();
        let mut measurement = Measurement::default();
        World::new(&scenario).sense(three, &mut measurement);
        // A fresh controller per step: its first step opens a reach-CBF interval and solves.
        group.bench_function(name, |b| {
            b.iter_batched_ref(
                || (formation_controller(&config).unwrap(), Command::default()),
                |(ctrl, cmd)| {
                    ctrl.step(black_box(&measurement), cmd);
                    assert_eq!(cmd.diagnostics.qp_solved, 1);
                },
                BatchSize::SmallInput,
            )
        });
    }
    group.finish();
}

/// The QP alone: with no bounds, and in the ball `|q| <= 0.5` where both it and the
/// half-space bind (the closed form's last case; a second-order cone for Clarabel).
fn qp_solve(c: &mut Criterion) {
    let problem = QpProblem {
        nominal: Vec2::new(0.4, -0.2),
        constraint: HalfSpace {
            normal: Vec2::new(0.3, 1.1),
            offset: 0.5,
        },
        bounds: None,
    };
    let in_ball = QpProblem {
        bounds: Some(InputLimit::Norm { radius: 0.5 }),
        ..problem
    };
    let mut group = c.benchmark_group("qp_solve");
    group.bench_function("projection", |b| {
        b.iter(|| ProjectionSolver.solve(black_box(&problem)))
    });
    let mut clarabel = ClarabelQp::new(None).unwrap();
    group.bench_function("clarabel", |b| {
        b.iter(|| clarabel.solve(black_box(&problem)))
    });
    group.bench_function("projection-ball", |b| {
        b.iter(|| ProjectionSolver.solve(black_box(&in_ball)))
    });
    let mut cone = ClarabelQp::new(Some(LimitKind::Norm)).unwrap();
    group.bench_function("clarabel-cone", |b| {
        b.iter(|| cone.solve(black_box(&in_ball)))
    });
    group.finish();
}

/// The QP with collision avoidance alone ([`SafeProblem`]: the exact active-set solver, and
/// Clarabel updated in place): a robot in the middle of `k` neighbours spread around it at
/// 0.5-0.9 m, closing at 1 m/s, with the reach-CBF half-space and the ball `|u| <= 2` (inside
/// it, on it), or the box; every neighbour's half-space is in the QP.
fn safe_qp(c: &mut Criterion) {
    let limit = Some(InputLimit::Norm { radius: 2.0 });
    let filter = SafetyFilter::new(
        SafetySpec {
            agent_radius: 0.15,
            braking_accel: 1.5,
            gamma: 1.0,
            relaxation_weight: 1.0e3,
            margin: None,
        },
        limit.map(|l: InputLimit<2>| l.largest_norm()),
    );
    let mut group = c.benchmark_group("safe_qp");
    for k in [0usize, 4, 8, 32] {
        let mut m = Measurement {
            neighbour_count: k as u32,
            ..Measurement::default()
        };
        for (j, n) in m.neighbours.iter_mut().take(k).enumerate() {
            let angle = j as f64 * 2.399; // the golden angle: spread all round
            let distance = 0.5 + 0.4 * (j as f64 / 32.0);
            let towards = [angle.cos(), angle.sin(), 0.0];
            n.relative_position = towards.map(|x| x * distance);
            n.relative_velocity = towards.map(|x| -x);
        }
        let reach = HalfSpace {
            normal: Vec2::new(1.0, 0.2),
            offset: 0.5,
        };
        let identity = nalgebra::Matrix2::identity();
        let problem = filter.problem(&m, &identity, Vec2::new(1.0, 0.5), Some(reach), limit);
        group.bench_function(format!("exact/{k}"), |b| {
            b.iter(|| black_box(black_box(&problem).solve()))
        });
        let boxed = SafeProblem {
            limit: Some(InputLimit::Box(InputBox {
                lower: Vec2::new(-2.0, -2.0),
                upper: Vec2::new(2.0, 2.0),
            })),
            ..problem
        };
        group.bench_function(format!("exact-box/{k}"), |b| {
            b.iter(|| black_box(black_box(&boxed).solve()))
        });
        // The nominal input outside the ball: the sphere binds, found by bisection.
        let on_sphere = SafeProblem {
            nominal: Vec2::new(3.0, 1.5),
            ..problem
        };
        group.bench_function(format!("exact-on-ball/{k}"), |b| {
            b.iter(|| black_box(black_box(&on_sphere).solve()))
        });
        let mut cone = ClarabelSafeQp::new(limit).expect("the structure");
        group.bench_function(format!("clarabel/{k}"), |b| {
            b.iter(|| black_box(cone.solve(black_box(&problem))))
        });
        let mut boxes = ClarabelSafeQp::new(boxed.limit).expect("the structure");
        group.bench_function(format!("clarabel-box/{k}"), |b| {
            b.iter(|| black_box(boxes.solve(black_box(&boxed))))
        });
    }
    group.finish();
}

criterion_group!(benches, follower_step, qp_solve, safe_qp);
criterion_main!(benches);
