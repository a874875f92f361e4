//! `orchestrator generate`: writes a generated swarm scenario.

use crate::cli::GenerateArgs;
use anyhow::{bail, Context, Result};
use orchestrator::generate::{generate, SwarmSpec};
use orchestrator::outln;
use std::process::ExitCode;

pub fn run(args: &GenerateArgs) -> Result<ExitCode> {
    if !(args.duration_s.is_finite() && args.duration_s > 0.0) {
        bail!(
            "--duration-s is {}: it must be a positive number of seconds",
            args.duration_s
        );
    }
    let text = generate(&SwarmSpec {
        agents: args.agents as usize,
        leaders: args.leaders as usize,
        seed: args.seed,
        duration: args.duration_s,
        solver: args.solver.clone(),
        dimension: args.dimension,
        safety: args.safety,
        obstacles: args.obstacles,
    })?;
    if let Some(dir) = args.out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    }
    std::fs::write(&args.out, text)
        .with_context(|| format!("cannot write {}", args.out.display()))?;
    outln!(
        "wrote {} ({} agents, seed {})",
        args.out.display(),
        args.agents,
        args.seed
    );
    Ok(ExitCode::SUCCESS)
}
