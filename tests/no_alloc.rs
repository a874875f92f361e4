//! The per-tick path (sensing, every controller's step, integration) allocates nothing once
//! running. A counting global allocator proves it; this file is its own test binary so that
//! nothing else shares the allocator.

use agent::{Controller, ControllerConfig};
use integration_tests::shipped;
use physics::World;
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use swarm_model::messages::{Command, Measurement};
use swarm_model::scenario::QpSolverKind;
use swarm_model::Vec2;

struct Counting;

thread_local! {
    static ALLOCATIONS: Cell<u64> = const { Cell::new(0) };
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocations() -> u64 {
    ALLOCATIONS.with(|c| c.get())
}

/// Allocations and QP solves during `ticks` ticks after a warm-up, for case (iii); the
/// window must solve enough QPs to mean something.
fn count(solver: QpSolverKind, ticks: usize) -> (u64, u64) {
    let mut scenario = shipped("paper-case-iii.toml");
    scenario.controller.qp_solver = solver;
    let n = scenario.agents.len();
    let mut controllers: Vec<Controller> = (0..n)
        .map(|i| Controller::new(&ControllerConfig::from_scenario(&scenario, i)).unwrap())
        .collect();
    let mut world = World::new(&scenario);
    let mut measurement = Measurement::default();
    let mut commands = vec![Command::default(); n];
    let mut inputs = vec![Vec2::zeros(); n];
    let mut tick = |world: &mut World, solves: &mut u64| {
        for i in 0..n {
            world.sense(i, &mut measurement);
            controllers[i].step(&measurement, &mut commands[i]);
            inputs[i] = Vec2::from(commands[i].input);
            *solves += u64::from(commands[i].diagnostics.qp_solved);
        }
        world.step(&inputs);
    };
    let mut warm = 0;
    for _ in 0..50 {
        tick(&mut world, &mut warm);
    }
    let mut solves = 0;
    let before = allocations();
    for _ in 0..ticks {
        tick(&mut world, &mut solves);
    }
    assert!(
        solves > 1000,
        "the window must exercise the QP ({solves} solves)"
    );
    (allocations() - before, solves)
}

#[test]
fn controller_and_physics_ticks_do_not_allocate_with_the_projection_solver() {
    let (allocs, _solves) = count(QpSolverKind::Projection, 8000);
    assert_eq!(allocs, 0);
}

/// Clarabel 0.11.1 itself allocates once per solve: `solve()` resets its timer tree, which
/// drops the "IP iteration" timer's child map, and re-inserting it allocates (404 bytes,
/// freed again; no growth). Nothing else on the path allocates. The projection solver is the
/// strictly allocation-free choice; this test pins the residual so that any change shows.
#[test]
fn clarabel_ticks_allocate_only_clarabels_one_timer_map_per_solve() {
    let (allocs, solves) = count(QpSolverKind::Clarabel, 8000);
    assert_eq!(
        allocs, solves,
        "{allocs} allocations in {solves} Clarabel solves"
    );
}
