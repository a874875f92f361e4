//! `orchestrator link-keys`: a key set for a run's link, made before the run, so that each
//! remote host can be given its file ahead of time (`run --link-keys DIR` uses the set).

use crate::cli::LinkKeysArgs;
use anyhow::Result;
use bridge::credentials::LinkKeys;
use orchestrator::outln;
use orchestrator::runner::remote_processes_of;
use std::process::ExitCode;

pub fn run(args: &LinkKeysArgs) -> Result<ExitCode> {
    let (scenario, _) = super::load_with_text(args.scenario.as_deref(), None)?;
    let per_process = match args.agents_per_process {
        crate::cli::AgentsPerProcess::Auto => None,
        crate::cli::AgentsPerProcess::Count(n) => Some(n as usize),
    };
    let processes = remote_processes_of(&scenario, per_process, &args.remote_agents)?;
    let keys = LinkKeys::generate(&processes)?;
    let files = keys.write(&args.out)?;
    outln!("authority {}", keys.ca_fingerprint);
    outln!(
        "physics host: {} (the run's router and gateways; keep it there)",
        LinkKeys::physics_host_path(&args.out).display()
    );
    for (p, file) in processes.iter().zip(&files) {
        outln!(
            "agent process {p}: {} (hand it to the host that serves it)",
            file.display()
        );
    }
    Ok(ExitCode::SUCCESS)
}
