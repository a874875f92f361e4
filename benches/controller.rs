//! One controller step, per QP solver, in the plane and in space: a follower whose reach-CBF
//! is active (every measured step solves the QP), and the QP solve alone.

use criterion::{criterion_group, criterion_main, BatchSize, Criterion};
use formation_controller::cbf::HalfSpace;
use formation_controller::formation_controller;
use formation_controller::qp::{ClarabelQp, ProjectionSolver, QpProblem, QpSolver};
use std::hint::black_box;
use swarm_model::messages::{Command, Measurement};
use swarm_model::scenario::QpSolverKind;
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

criterion_group!(benches, follower_step, qp_solve);
criterion_main!(benches);
