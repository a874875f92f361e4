//! The formation controller driven from another program, as an onboard computer would: build
//! each agent's controller from its configuration, then at every tick hand it the measurement
//! and apply its command. Here the world of this project stands in for the robots' sensors and
//! motors; on a robot, `Measurement` is filled from the sensors and `Command.input` goes to
//! the actuators.
//!
//! `cargo run --release -p swarm-examples --example embed_controller`

use anyhow::Result;
use formation_controller::{Controller, FormationController};
use nalgebra::Vector3;
use swarm_model::messages::{Command, Measurement};
use swarm_model::scenario::QpSolverKind;
use swarm_model::{Scenario, DEFAULT_SCENARIO};
use swarm_world::World;

fn main() -> Result<()> {
    let mut scenario = Scenario::from_toml(DEFAULT_SCENARIO, "embedded case (iii)")?;
    // The exact projection is the solver an embedded (no_std, no-heap) build has.
    scenario.controller.qp_solver = QpSolverKind::Projection;
    let mut controllers = (0..scenario.agents.len())
        .map(|i| Ok(FormationController::new(&scenario.controller_config(i)?)?))
        .collect::<Result<Vec<_>>>()?;

    let mut world = World::new(&scenario);
    let (mut measurement, mut command) = (Measurement::default(), Command::default());
    let mut inputs = vec![Vector3::zeros(); controllers.len()];
    for _ in 0..scenario.steps() {
        for (i, controller) in controllers.iter_mut().enumerate() {
            world.sense(i, &mut measurement);
            controller.step(&measurement, &mut command);
            inputs[i] = Vector3::from(command.input);
        }
        world.step(&inputs);
    }
    let t = world.time();
    let plan = scenario.plan.sample(t).offset;
    let error: f64 = scenario
        .agents
        .iter()
        .enumerate()
        .filter(|(_, a)| !a.is_leader())
        .map(|(i, a)| (world.position(i) - (a.desired + plan)).norm())
        .sum::<f64>()
        / scenario.follower_indices().len() as f64;
    println!(
        "{} agents flown {t:.2} s: mean follower formation error {error:.4} m",
        controllers.len()
    );
    Ok(())
}
