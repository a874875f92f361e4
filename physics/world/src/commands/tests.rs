use super::*;
use swarm_model::scenario::{
    BoundShape, DifferentialDriveBounds, DoubleIntegratorBounds, DynamicsKind, InputBounds,
};

fn scenario() -> Scenario {
    let mut s = Scenario::from_toml(swarm_model::DEFAULT_SCENARIO, "test").unwrap();
    s.input_bounds = InputBounds {
        double_integrator: Some(DoubleIntegratorBounds {
            max_accel: 2.0,
            shape: BoundShape::Box,
        }),
        differential_drive: Some(DifferentialDriveBounds {
            max_accel: 1.0,
            max_turn_rate: 3.0,
        }),
        quadrotor: None,
    };
    s
}

fn command(s: &Scenario, agent: usize, tick: u64, input: [f64; 2]) -> Command {
    Command {
        format_version: MESSAGE_FORMAT_VERSION,
        agent_id: s.agents[agent].id,
        tick,
        input: [input[0], input[1], 0.0],
        ..Command::default()
    }
}

fn bodies(s: &Scenario) -> Vec<BodyState> {
    s.agents
        .iter()
        .map(|a| BodyState::new(a.dynamics, a.initial_position, Vec3::new(1.0, 0.5, 0.0)))
        .collect()
}

#[test]
fn accepts_the_ticks_command_and_holds_it_on_a_miss() {
    let s = scenario();
    let b = bodies(&s);
    let mut book = CommandBook::new(&s, 10);
    book.begin_tick();
    assert!(book
        .offer(0, 5, 0.005, &command(&s, 0, 5, [0.5, -0.5]))
        .is_ok());
    book.settle(5, 0.005, &b);
    assert_eq!(book.inputs()[0], Vec3::new(0.5, -0.5, 0.0));
    assert_eq!(book.counts[0].accepted, 1);
    // Agents that sent nothing missed the tick and keep their previous (zero) input.
    assert_eq!(book.counts[1].deadline_misses, 1);
    book.begin_tick();
    book.settle(6, 0.006, &b);
    assert_eq!(book.inputs()[0], Vec3::new(0.5, -0.5, 0.0), "held");
    assert_eq!(book.counts[0].deadline_misses, 1);
}

#[test]
fn discards_late_and_rejects_malformed_or_out_of_bounds_commands() {
    let s = scenario();
    let mut book = CommandBook::new(&s, 10);
    book.begin_tick();
    assert_eq!(
        book.offer(0, 5, 0.0, &command(&s, 0, 4, [0.0, 0.0])),
        Err(Rejection::Stale)
    );
    assert_eq!(book.counts[0].late_discarded, 1);
    for bad in [[f64::NAN, 0.0], [0.0, f64::INFINITY], [2.5, 0.0]] {
        assert!(
            book.offer(0, 5, 0.0, &command(&s, 0, 5, bad)).is_err(),
            "{bad:?}"
        );
    }
    let mut wrong = command(&s, 0, 5, [0.0, 0.0]);
    wrong.agent_id = 99;
    assert_eq!(book.offer(0, 5, 0.0, &wrong), Err(Rejection::WrongAgent));
    wrong = command(&s, 0, 5, [0.0, 0.0]);
    wrong.format_version = 0;
    assert_eq!(book.offer(0, 5, 0.0, &wrong), Err(Rejection::WrongFormat));
    assert_eq!(book.counts[0].rejected, 5);
    assert_eq!(book.faults.len(), 1, "the first rejection is an event");
    assert_eq!(book.faults[0].kind, FaultKind::RejectedCommand);
    // On the bound itself, a few ulps over, is fine; a duplicate is not.
    assert!(book
        .offer(0, 5, 0.0, &command(&s, 0, 5, [2.0 + 1e-15, -2.0]))
        .is_ok());
    assert_eq!(
        book.offer(0, 5, 0.0, &command(&s, 0, 5, [0.0, 0.0])),
        Err(Rejection::Duplicate)
    );
    assert!(!book.has_fresh(1));
}

#[test]
fn safe_stop_after_too_many_misses_then_recovery() {
    let s = scenario();
    let b = bodies(&s);
    let mut book = CommandBook::new(&s, 3);
    for tick in 0..3 {
        book.begin_tick();
        for a in 1..s.agents.len() {
            assert!(book
                .offer(a, tick, 0.0, &command(&s, a, tick, [0.1, 0.1]))
                .is_ok());
        }
        book.settle(tick, tick as f64 * 1e-3, &b);
    }
    assert!(book.is_safe_stopped(0));
    assert!(!book.is_expected(0), "lockstep no longer waits for it");
    assert_eq!(book.counts[0].safe_stop_ticks, 1);
    assert_eq!(book.applied()[0], Applied::Braked);
    assert_eq!(book.applied()[1], Applied::Fresh);
    let u = book.inputs()[0];
    let expected = safe_stop_input(&b[0]);
    assert_eq!(u, expected);
    assert!(u.dot(&b[0].velocity()) < 0.0, "the safe stop brakes");
    assert_eq!(book.faults[0].kind, FaultKind::SafeStop);
    assert_eq!(book.faults[0].tick, 2);

    book.begin_tick();
    assert!(book
        .offer(0, 3, 0.003, &command(&s, 0, 3, [0.2, 0.0]))
        .is_ok());
    book.settle(3, 0.003, &b);
    assert!(!book.is_safe_stopped(0));
    assert_eq!(book.applied()[0], Applied::Ramp);
    assert_eq!(book.applied()[1], Applied::Held, "agent 1 missed tick 3");
    assert_eq!(book.faults.last().unwrap().kind, FaultKind::Recovered);
    // Leaving the safe stop is smooth: from the brake to the command over the ramp, then the
    // command itself.
    let brake = expected;
    let target = Vec3::new(0.2, 0.0, 0.0);
    let ramp = (RECOVERY_RAMP_S / s.simulation.dt).round() as u64;
    let first = book.inputs()[0];
    assert!(
        (first - (brake + (target - brake) / ramp as f64)).norm() < 1e-12,
        "{first}"
    );
    let mut previous = first;
    for tick in 4..4 + ramp {
        book.begin_tick();
        assert!(book
            .offer(0, tick, 0.0, &command(&s, 0, tick, [0.2, 0.0]))
            .is_ok());
        book.settle(tick, 0.0, &b);
        let step = (book.inputs()[0] - previous).norm();
        assert!(
            step <= (target - brake).norm() / ramp as f64 + 1e-12,
            "a jump of {step}"
        );
        previous = book.inputs()[0];
    }
    assert_eq!(book.inputs()[0], target);
    assert_eq!(book.applied()[0], Applied::Fresh, "the ramp is over");
    book.coast(&b);
    assert!(book.applied().iter().all(|&a| a == Applied::Coasted));
    assert_eq!(book.counts[0].recoveries, 1);
    assert_eq!(book.counts[0].recovery_ramp_ticks, ramp);
}

#[test]
fn the_safe_stop_of_a_differential_drive_robot_stops_turning_and_stays_in_bounds() {
    let body = BodyState::DifferentialDrive {
        position: Vec3::zeros(),
        speed: 3.0,
        heading: 0.4,
    };
    assert_eq!(safe_stop_input(&body), Vec3::new(-6.0, 0.0, 0.0));
    let s = scenario();
    let dd = s
        .agents
        .iter()
        .position(|a| a.dynamics == DynamicsKind::DifferentialDrive)
        .expect("case (iii) has differential-drive robots");
    let limits =
        InputLimit::for_dynamics(&s.input_bounds, DynamicsKind::DifferentialDrive).unwrap();
    assert_eq!(
        limits.clamp(safe_stop_input(&body)),
        Vec3::new(-1.0, 0.0, 0.0)
    );
    assert!(dd > 0);
}

#[test]
fn every_discarded_command_is_counted_by_its_reason() {
    let s = scenario();
    let mut book = CommandBook::new(&s, 10);
    book.begin_tick();
    let mut wrong_agent = command(&s, 0, 5, [0.0, 0.0]);
    wrong_agent.agent_id = 99;
    let mut wrong_format = command(&s, 0, 5, [0.0, 0.0]);
    wrong_format.format_version = 1;
    for c in [
        command(&s, 0, 4, [0.0, 0.0]),
        command(&s, 0, 5, [f64::NAN, 0.0]),
        command(&s, 0, 5, [0.0, f64::NEG_INFINITY]),
        command(&s, 0, 5, [0.0, 2.5]),
        wrong_agent,
        wrong_format,
        command(&s, 0, 6, [0.0, 0.0]),
    ] {
        assert!(book.offer(0, 5, 0.005, &c).is_err());
    }
    assert!(book
        .offer(0, 5, 0.005, &command(&s, 0, 5, [0.1, 0.1]))
        .is_ok());
    assert!(book
        .offer(0, 5, 0.005, &command(&s, 0, 5, [0.1, 0.1]))
        .is_err());
    let r = book.counts[0].rejections;
    assert_eq!(
        r,
        RejectionCounts {
            not_finite: 2,
            out_of_bounds: 1,
            wrong_agent: 1,
            wrong_format: 1,
            duplicate: 1,
            future_tick: 1,
            stale: 1,
        }
    );
    assert_eq!(book.counts[0].rejected, 7, "everything but the stale one");
    assert_eq!(book.counts[0].late_discarded, 1);
    assert_eq!(
        book.faults[0].reason,
        Some(Rejection::NotFinite),
        "the first rejection's reason"
    );
    assert_eq!(book.rejection_totals(), r);
    assert_eq!(book.pending(), s.agents.len() - 1);
}

#[test]
fn recorded_codes_of_rejections_and_applied_inputs_read_back() {
    assert_eq!(Rejection::from_code(0), Ok(None));
    for r in Rejection::ALL {
        assert_eq!(Rejection::from_code(r.code()), Ok(Some(r)));
    }
    assert_eq!(Rejection::from_code(8), Err(8));
    for a in Applied::ALL {
        assert_eq!(Applied::from_u8(a as u8), Some(a));
    }
    assert_eq!(Applied::from_u8(5), None);
}

#[test]
fn next_tick_actuation_applies_each_decision_one_tick_later_and_coasts_on_it() {
    let mut s = scenario();
    s.simulation.actuation = Actuation::NextTick;
    let b = bodies(&s);
    let mut book = CommandBook::new(&s, 10);
    let offer = |book: &mut CommandBook, tick: u64, x: f64| {
        book.begin_tick();
        assert!(book
            .offer(0, tick, 0.0, &command(&s, 0, tick, [x, 0.0]))
            .is_ok());
        book.settle(tick, 0.0, &b);
    };
    offer(&mut book, 0, 0.1);
    assert_eq!(
        book.inputs()[0],
        Vec3::zeros(),
        "nothing decided before tick 0"
    );
    assert_eq!(book.applied()[0], Applied::Held);
    assert_eq!(
        book.counts[0].accepted, 1,
        "counted when it came, not when it acts"
    );
    offer(&mut book, 1, 0.2);
    assert_eq!(
        book.inputs()[0],
        Vec3::new(0.1, 0.0, 0.0),
        "tick 0's command acts at tick 1"
    );
    assert_eq!(book.applied()[0], Applied::Fresh);
    // Physics stalls: the decision that was due (tick 1's) acts, and keeps acting.
    book.coast(&b);
    assert_eq!(book.inputs()[0], Vec3::new(0.2, 0.0, 0.0));
    book.coast(&b);
    assert_eq!(book.inputs()[0], Vec3::new(0.2, 0.0, 0.0));
    assert_eq!(book.applied()[0], Applied::Coasted);
    // A miss is decided as a hold and acts a tick later too.
    book.begin_tick();
    book.settle(4, 0.0, &b);
    assert_eq!(book.inputs()[0], Vec3::new(0.2, 0.0, 0.0));
    assert_eq!(
        book.applied()[0],
        Applied::Held,
        "tick 1's, acting again after the stall"
    );
    offer(&mut book, 5, 0.3);
    assert_eq!(
        book.applied()[0],
        Applied::Held,
        "tick 4's hold acts at tick 5"
    );
    assert_eq!(book.inputs()[0], Vec3::new(0.2, 0.0, 0.0));
}

#[test]
fn a_safe_stopped_agent_is_waited_for_again_once_a_late_command_of_its_arrives() {
    let s = scenario();
    let b = bodies(&s);
    let n = s.agents.len();
    let mut book = CommandBook::new(&s, 2);
    for tick in 0..2 {
        book.begin_tick();
        for a in 1..n {
            assert!(book
                .offer(a, tick, 0.0, &command(&s, a, tick, [0.1, 0.1]))
                .is_ok());
        }
        book.settle(tick, 0.0, &b);
    }
    assert!(book.is_safe_stopped(0));
    book.begin_tick();
    assert_eq!(book.pending(), n - 1, "the braked agent is not waited for");
    for a in 1..n {
        assert!(book
            .offer(a, 2, 0.0, &command(&s, a, 2, [0.1, 0.1]))
            .is_ok());
    }
    assert_eq!(book.pending(), 0, "a silent braked agent is not waited for");
    // Its answer to tick 1 comes in during tick 2: it lives, only late.
    assert_eq!(
        book.offer(0, 2, 0.0, &command(&s, 0, 1, [0.1, 0.1])),
        Err(Rejection::Stale)
    );
    assert_eq!(book.pending(), 1, "now tick 2 waits for it");
    assert!(book
        .offer(0, 2, 0.0, &command(&s, 0, 2, [0.1, 0.1]))
        .is_ok());
    assert_eq!(book.pending(), 0);
    book.settle(2, 0.0, &b);
    assert!(!book.is_safe_stopped(0), "and it rejoined");
}
