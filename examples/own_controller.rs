//! A controller of your own under the three runtimes, with no change to the project's crates:
//! 1. `sim`: the whole swarm in this process;
//! 2. `run`: physics and agent processes over iceoryx2 (the agents are the `own_agent`
//!    example binary), in lockstep, recorded to `recording.mcap`;
//! 3. `replay`: the recording's commands recomputed by fresh controllers, bit for bit.
//!
//! `cargo build --release --workspace --examples`, then
//! `target/release/examples/own_controller [OUT]`.

use anyhow::{bail, Context, Result};
use orchestrator::replay::{replay_with, ReplayOptions};
use orchestrator::runner::{run_swarm, RunMode, RunOptions};
use orchestrator::sim::{simulate_recorded, SimRecording};
use std::path::PathBuf;
use swarm_examples::{NormLimitedControllers, EXAMPLE_LIMIT};
use swarm_model::{Scenario, DEFAULT_SCENARIO};
use swarm_recording::RecordMode;

fn main() -> Result<()> {
    let out = std::env::args_os()
        .nth(1)
        .map_or_else(|| PathBuf::from("out/own-controller"), PathBuf::from);
    let scenario = Scenario::from_toml(DEFAULT_SCENARIO, "embedded case (iii)")?;
    let factory = NormLimitedControllers {
        limit: EXAMPLE_LIMIT,
    };

    let sim = simulate_recorded(&scenario, &factory, SimRecording::default(), |_| {})?;
    println!(
        "sim:    {} ticks, final formation error {:.4} m",
        sim.summary.ticks, sim.summary.final_formation_error_mean
    );

    // The examples' binaries sit in target/<profile>/examples, physics one folder up.
    let exe = std::env::current_exe()?;
    let examples = exe.parent().context("the example has no folder")?;
    let opts = RunOptions {
        mode: RunMode::Lockstep,
        record: Some(RecordMode::Full),
        plots: false,
        agent_binary: Some(examples.join("own_agent")),
        bin_dir: examples.parent().map(PathBuf::from),
        ..RunOptions::default()
    };
    std::fs::create_dir_all(&out)?;
    let run = run_swarm(DEFAULT_SCENARIO, &scenario, &out, &opts)?;
    if let Some(failure) = run.run_failure() {
        bail!("the run failed: {failure}");
    }
    println!(
        "run:    {} ticks, final formation error {:.4} m, {} deadline misses",
        run.summary.ticks,
        run.summary.final_formation_error_mean,
        run.deadline_misses()
    );
    if run.summary.final_formation_error_mean != sim.summary.final_formation_error_mean {
        bail!("lockstep and sim differ: the runtimes did not run the same controller");
    }

    let replayed = replay_with(&out, &ReplayOptions::default(), &factory)?;
    if let Some(d) = replayed.divergence {
        bail!("replay diverged: {d}");
    }
    println!(
        "replay: {} commands of {} agents recomputed bit for bit",
        replayed.compared, replayed.agents
    );
    Ok(())
}
