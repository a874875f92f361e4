//! The per-tick path (sensing, every controller's step, integration) allocates nothing once
//! running. A counting global allocator proves it; this file is its own test binary so that
//! nothing else shares the allocator.

use formation_controller::{formation_controller, Controller};
use integration_tests::shipped;
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use swarm_model::messages::{Command, Measurement};
use swarm_model::scenario::QpSolverKind;
use swarm_model::Vec3;
use swarm_world::World;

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

/// Allocations and QP solves during `ticks` ticks after a warm-up, for the shipped scenario
/// `name`; the window must solve enough QPs to mean something.
fn count(name: &str, solver: QpSolverKind, ticks: usize) -> (u64, u64) {
    let mut scenario = shipped(name);
    scenario.controller.qp_solver = solver;
    let n = scenario.agents.len();
    let mut controllers: Vec<Box<dyn Controller>> = (0..n)
        .map(|i| formation_controller(&scenario.controller_config(i).unwrap()).unwrap())
        .collect();
    let mut world = World::new(&scenario);
    let mut measurement = Measurement::default();
    let mut commands = vec![Command::default(); n];
    let mut inputs = vec![Vec3::zeros(); n];
    let mut tick = |world: &mut World, solves: &mut u64| {
        for i in 0..n {
            world.sense(i, &mut measurement);
            controllers[i].step(&measurement, &mut commands[i]);
            inputs[i] = Vec3::from(commands[i].input);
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
    // In the plane (case iii) and in space (its aerial version, with a ball bound).
    for name in ["paper-case-iii.toml", "aerial-case-iii.toml"] {
        let (allocs, _solves) = count(name, QpSolverKind::Projection, 8000);
        assert_eq!(allocs, 0, "{name}");
    }
}

/// Clarabel 0.11.1 itself allocates once per solve: `solve()` resets its timer tree, which
/// drops the "IP iteration" timer's child map, and re-inserting it allocates (404 bytes,
/// freed again; no growth). Nothing else on the path allocates. The projection solver is the
/// strictly allocation-free choice; this test pins the residual so that any change shows.
#[test]
fn clarabel_ticks_allocate_only_clarabels_one_timer_map_per_solve() {
    let (allocs, solves) = count("paper-case-iii.toml", QpSolverKind::Clarabel, 8000);
    assert_eq!(
        allocs, solves,
        "{allocs} allocations in {solves} Clarabel solves"
    );
}

/// The one tick pipeline itself (sense, deliver, collect, settle, record, integrate) with the
/// controllers called in place, as `sim` runs it, allocates nothing; only the recorder it feeds
/// in `sim` (and on physics's recorder thread) keeps rows. A sink that copies each tick into
/// one reused frame, as the recorder thread's link does, stands in for it here.
#[test]
fn the_tick_pipeline_with_controllers_in_process_does_not_allocate() {
    use orchestrator::sim::InProcessControllers;
    use swarm_world::{Frame, FrameSink, Settled, TickPipeline};

    struct Capture(Frame);
    impl FrameSink for Capture {
        fn record(&mut self, tick: &Settled<'_>) {
            self.0.capture(tick);
        }
    }

    let mut scenario = shipped("paper-case-iii.toml");
    scenario.controller.qp_solver = QpSolverKind::Projection;
    let mut source =
        InProcessControllers::new(&scenario, &agent::factory::PaperControllers).unwrap();
    let mut pipeline = TickPipeline::new(&scenario, 100);
    let mut sink = Capture(Frame::new(scenario.agents.len()));
    for _ in 0..50 {
        pipeline.tick(&mut source, &mut sink, 0);
    }
    let before = allocations();
    let mut solves = 0;
    for _ in 0..8000 {
        pipeline.tick(&mut source, &mut sink, 0);
        solves += source
            .commands()
            .iter()
            .map(|c| u64::from(c.diagnostics.qp_solved))
            .sum::<u64>();
    }
    let allocated = allocations() - before;
    assert!(
        solves > 1000,
        "the window exercises the QP ({solves} solves)"
    );
    assert_eq!(allocated, 0);
    assert_eq!(
        pipeline.book().counts[0].accepted,
        8050,
        "every command accepted"
    );
}

/// iceoryx2 0.10 allocates one small block each time a sample (here a batch) is loaned: `loan_uninit()`
/// wraps the chunk's shared state in an `Rc` (iceoryx2-cal, arc_sync_policy/single_threaded.rs).
/// Sending, receiving, releasing, notifying and waiting allocate nothing. This pins down the
/// only allocation the runtime test below allows.
#[test]
fn iceoryx2_allocates_once_per_loaned_sample_and_nowhere_else() {
    use swarm_runtime::ipc::{self, RunServices, RunShape};
    ipc::quiet_logging();
    let run_id = format!("noallocloan{}", std::process::id());
    let _domain = swarm_runtime::ipc::domain::RunDomain::claim(&run_id).unwrap();
    let services = RunServices::new(
        &run_id,
        RunShape {
            agents: 1,
            processes: 1,
        },
    )
    .unwrap();
    let node = services.create_node("loan-check").unwrap();
    let m = services.measurements(&node, 0, true).unwrap();
    let publisher = ipc::batch_publisher(&m, "measurement publisher", 0, 3).unwrap();
    let subscriber = m.subscriber_builder().create().unwrap();
    let wake = services.wake(&node, 0, true).unwrap();
    let notifier = wake.notifier_builder().create().unwrap();
    let listener = wake.listener_builder().create().unwrap();
    let mut per_call = [0u64; 5];
    for k in 0..200u64 {
        let a0 = allocations();
        let mut sample = publisher.loan_slice(3).unwrap();
        let a1 = allocations();
        sample.payload_mut()[2].tick = k;
        sample.send().unwrap();
        let a2 = allocations();
        let received = subscriber.receive().unwrap().expect("sent just now");
        assert_eq!(received.payload()[2].tick, k);
        drop(received);
        let a3 = allocations();
        notifier.notify().unwrap();
        let a4 = allocations();
        let timeout = std::time::Duration::from_millis(100);
        ipc::wait_for_notifications(&listener, timeout, |_| {}).unwrap();
        let a5 = allocations();
        if k >= 10 {
            for (slot, d) in per_call
                .iter_mut()
                .zip([a1 - a0, a2 - a1, a3 - a2, a4 - a3, a5 - a4])
            {
                *slot += d;
            }
        }
    }
    assert_eq!(
        per_call,
        [190, 0, 0, 0, 0],
        "loan, send, receive+release, notify, wait"
    );
}

/// Physics's tick and an agent process's wake-up, over real iceoryx2 services: both sides
/// run on this thread in turn (physics publishes, the agent process answers, physics collects),
/// so the thread-local count covers exactly the two per-tick paths. The recorder thread
/// allocates its time-series rows on its own thread, off the hot path. The only allocations
/// are iceoryx2's one per loaned sample (see above): one per measurement batch and one per
/// command batch.
#[test]
fn physics_tick_and_agent_wakeup_allocate_only_iceoryx2_loans() {
    use agent::server::AgentServer;
    use physics::ports::PhysicsPorts;
    use physics::{Pacing, PhysicsLoop};
    use std::time::Duration;
    use swarm_runtime::clock::now_ns;
    use swarm_runtime::ipc::{self, RunServices, RunShape};

    let mut scenario = shipped("paper-case-iii.toml");
    scenario.controller.qp_solver = QpSolverKind::Projection;
    let n = scenario.agents.len();
    ipc::quiet_logging();
    let run_id = format!("noalloc{}", std::process::id());
    let _domain = swarm_runtime::ipc::domain::RunDomain::claim(&run_id).unwrap();
    let services = RunServices::new(
        &run_id,
        RunShape {
            agents: n,
            processes: 1,
        },
    )
    .unwrap();
    let ids = scenario.ids();
    let one_process = std::iter::once(0..n).collect::<Vec<_>>();
    let ports = PhysicsPorts::create(&services, &one_process).unwrap();
    let mut server = AgentServer::connect(
        &scenario,
        &services,
        0,
        0..n,
        &agent::factory::PaperControllers,
        Duration::from_secs(5),
    )
    .unwrap();
    ports
        .wait_for_agents(&ids, &vec![0; n], Duration::from_secs(5), || false)
        .unwrap();
    // Real-time pacing, as on a robot; the deadline is generous because the commands are in
    // before collection starts. (Lockstep may block on a recorder that lags, and blocking on a
    // crossbeam channel registers a waker, which can allocate.)
    // Every 50th tick the agents stay silent: physics waits out the 5 ms deadline, records
    // the misses, and resolves them when the next command comes (a skipped measurement).
    let pacing = Pacing::Realtime {
        deadline_ns: 5_000_000,
        spin_ns: 0,
    };
    let misses = std::env::temp_dir().join(format!("noalloc-misses-{}.csv", std::process::id()));
    let outputs = physics::physics_loop::LoopOutputs {
        misses: Some(misses.clone()),
        ..Default::default()
    };
    let mut physics = PhysicsLoop::new(&scenario, ports, n, pacing, 100, outputs).unwrap();
    let mut k = 0u64;
    let mut tick = |physics: &mut PhysicsLoop, server: &mut AgentServer| {
        let silent = k % 50 == 49;
        k += 1;
        let release = now_ns();
        let a0 = allocations();
        physics.start_tick(release);
        let a1 = allocations();
        if !silent {
            assert_eq!(server.serve_once(Duration::from_secs(1)), n);
        }
        let a2 = allocations();
        physics.complete_tick();
        let a3 = allocations();
        if std::env::var("DEBUG_ALLOC").is_ok() {
            eprintln!("{} {} {}", a1 - a0, a2 - a1, a3 - a2);
        }
    };
    for _ in 0..100 {
        tick(&mut physics, &mut server);
    }
    let before = allocations();
    for _ in 0..2000 {
        tick(&mut physics, &mut server);
    }
    let allocated = allocations() - before;
    let done = physics.finish().unwrap();
    let accepted: u64 = done.book.counts.iter().map(|c| c.accepted).sum();
    let silent_ticks = 2100 / 50;
    assert_eq!(
        accepted,
        (2100 - silent_ticks) * n as u64,
        "every command but the silent ticks' is accepted"
    );
    assert!(done.summary.qp.solves > 1000, "the window exercises the QP");
    let records = std::fs::read_to_string(&misses).unwrap();
    let _ = std::fs::remove_file(&misses);
    let count = |answer: &str| {
        records
            .lines()
            .skip(1)
            .filter(|l| l.contains(answer))
            .count() as u64
    };
    // The last tick is silent too, and no command comes after it.
    assert_eq!(
        count(",skipped,"),
        (silent_ticks - 1) * n as u64,
        "each missed agent-tick is recorded, resolved by the next command"
    );
    assert_eq!(count(",none,"), n as u64, "the last one never answered");
    // One measurement batch per tick and one command batch per answered tick for the one
    // agent process.
    let loans = 2000 + (2000 - 2000 / 50);
    assert_eq!(
        allocated, loans,
        "the per-tick path allocated {allocated} times; iceoryx2's loans account for {loans}"
    );
}
