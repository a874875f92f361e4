//! `orchestrator replay`: a recording's commands computed again and compared bit for bit.

use crate::cli::ReplayArgs;
use anyhow::{bail, Result};
use orchestrator::replay::{replay, ReplayOptions};
use orchestrator::{errln, outln};
use std::process::ExitCode;

/// Exit code of a replay that found a divergence.
const EXIT_DIVERGED: u8 = 1;
/// Exit code of a replay that could compare nothing.
const EXIT_NOTHING_COMPARED: u8 = 2;

pub fn run(args: &ReplayArgs) -> Result<ExitCode> {
    for (flag, v) in [("--from", args.from), ("--to", args.to)] {
        if v.is_some_and(|t| !t.is_finite() || t < 0.0) {
            bail!("{flag} is {v:?}: it must be a mission time in seconds, 0 or more");
        }
    }
    if let (Some(from), Some(to)) = (args.from, args.to) {
        if from > to {
            bail!("--from {from} is after --to {to}: nothing to compare");
        }
    }
    let opts = ReplayOptions {
        agent: args.agent,
        from: args.from,
        to: args.to,
        world: args.world,
        scenario: args.scenario.clone(),
    };
    let out = replay(&args.run, &opts)?;
    for g in &out.gaps {
        errln!(
            "  not replayed: agent {} from tick {} ({} command(s)): {}",
            g.agent,
            g.tick,
            g.commands,
            g.reason
        );
    }
    let secs = out.elapsed.as_secs_f64();
    let rate = out.steps as f64 / secs.max(1e-9);
    if let Some(d) = &out.divergence {
        outln!("diverged: {d}");
        outln!(
            "  {} command(s) identical before it; {} agent-steps in {:.2} s",
            out.compared.saturating_sub(u64::from(d.what == "command")),
            out.steps,
            secs
        );
        return Ok(ExitCode::from(EXIT_DIVERGED));
    }
    let world_checked = args.world && out.states_compared > 0;
    if world_checked {
        outln!(
            "identical world: {} states and {} measurements re-integrated and re-sensed bit for bit",
            out.states_compared,
            out.measurements_compared
        );
    }
    if out.compared == 0 {
        if world_checked {
            // A black box's windows hold no command a fresh controller could answer from its
            // start, but the world check compared every state it holds: that is the result.
            errln!("no command was replayed: the world check is the result");
            return Ok(ExitCode::SUCCESS);
        }
        errln!("nothing was compared: no command of the recording could be replayed");
        return Ok(ExitCode::from(EXIT_NOTHING_COMPARED));
    }
    let ticks = match (out.first_tick, out.last_tick) {
        (Some(a), Some(b)) => format!("ticks {a}..={b}"),
        _ => String::new(),
    };
    outln!(
        "identical: {} commands of {} agent(s) bit for bit ({ticks}); {} agent-steps in {:.2} s ({:.0} steps/s)",
        out.compared,
        out.agents,
        out.steps,
        secs,
        rate
    );
    Ok(ExitCode::SUCCESS)
}
