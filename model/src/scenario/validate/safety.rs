//! `[safety]`: the numbers, the robots it can protect, and a start and a formation it allows.

use super::Rules;
use crate::geometry::Vec3;
use crate::scenario::{DynamicsKind, Scenario};
use crate::sensing::SensingRange;
use swarm_types::InputLimit;

/// The rules of `[safety]` on a resolved scenario (its agents and limits known).
pub(super) fn check(r: &mut Rules, s: &Scenario) {
    let Some(safety) = s.safety else { return };
    r.positive("safety.agent_radius", safety.agent_radius);
    r.positive("safety.braking_accel", safety.braking_accel);
    r.positive("safety.gamma", safety.gamma);
    r.positive("safety.relaxation_weight", safety.relaxation_weight);
    if let Some(margin) = safety.margin {
        r.check(
            margin.is_finite() && margin >= 0.0,
            "safety.margin",
            margin,
            "must be a finite number >= 0",
        );
    }
    if !r.violations.is_empty() {
        return;
    }
    let contact = 2.0 * safety.agent_radius;
    r.check(
        contact < s.sensing.lambda,
        "safety.agent_radius",
        safety.agent_radius,
        &format!(
            "two radii must be less than the sensing range lambda = {} (a robot senses the neighbours it must avoid)",
            s.sensing.lambda
        ),
    );
    for (i, agent) in s.agents.iter().enumerate() {
        if let Some(reach) = s.input_limit(i).map(|l| braking_reach(&l, agent.dynamics)) {
            r.check(
                safety.braking_accel <= reach,
                "safety.braking_accel",
                safety.braking_accel,
                &format!(
                    "must be at most what agent {}'s input limit delivers against its velocity ({reach} m/s^2)",
                    agent.id
                ),
            );
        }
    }
    check_distances(r, s, contact);
}

/// The braking a limit delivers against any velocity the robot can have: for a double
/// integrator in every direction (a box's nearest face, a ball's radius), for a quadrotor in
/// every direction from hover (the thrust set's nearest boundary from `w = g e_z`: the ball's,
/// the lift floor's or the tilt cone's), for a differential drive along its heading (its
/// `max_accel`).
fn braking_reach(limit: &InputLimit<3>, dynamics: DynamicsKind) -> f64 {
    match (limit, dynamics) {
        (InputLimit::Box(b), DynamicsKind::DifferentialDrive) => (-b.lower[0]).min(b.upper[0]),
        (InputLimit::Box(b), _) => (0..3)
            .map(|k| (-b.lower[k]).min(b.upper[k]))
            .fold(f64::INFINITY, f64::min),
        (InputLimit::Norm { radius }, _) => *radius,
        (InputLimit::Thrust(t), _) => t.reach_from_hover(),
    }
}

/// No two robots start, or are meant to fly, within two radii of each other (the pairs found
/// through the sensing grid, at the contact distance).
fn check_distances(r: &mut Rules, s: &Scenario, contact: f64) {
    let agents = &s.agents;
    let within = SensingRange::new(contact);
    let starts: Vec<Vec3> = agents.iter().map(|a| a.initial_position).collect();
    for (i, j) in within.edges(&starts) {
        let apart = (starts[i] - starts[j]).norm();
        if apart < contact {
            r.fail(
                format!("agents[{i}].initial_position"),
                starts[i].as_slice(),
                format!(
                    "agents {} and {} start {apart:.4} m apart, within two radii ({contact} m: safety.agent_radius = {})",
                    agents[i].id, agents[j].id, contact / 2.0
                ),
            );
        }
    }
    let desired: Vec<Vec3> = agents.iter().map(|a| a.desired).collect();
    for (i, j) in within.edges(&desired) {
        let apart = (desired[i] - desired[j]).norm();
        if apart < contact {
            r.fail(
                "safety.agent_radius",
                contact / 2.0,
                format!(
                    "agents {} and {} are meant to fly {apart:.4} m apart: two radii must fit between every pair of desired positions",
                    agents[i].id, agents[j].id
                ),
            );
        }
    }
}
