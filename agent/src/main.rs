//! An agent process: hosts one or more agents' controllers (`--agents-per-process`), each
//! seeing only its own local measurements from physics. Started by `orchestrator run`; runs
//! until SIGTERM/SIGINT or until its parent dies.

use agent::host::{AgentHost, HostCounts};
use agent::process::{run_main, AgentProcess};
use agent::status::{HostStatus, Startup, HOST_STATUS_SCHEMA_VERSION};
use anyhow::{Context, Result};
use clap::Parser;
use std::time::Duration;
use swarm_runtime::process::ProcessArgs;
use swarm_runtime::{realtime, signals};

#[derive(Parser, Debug)]
#[command(
    name = "agent",
    version,
    about = "An agent controller process of the swarm (started by `orchestrator run`)."
)]
struct Args {
    #[command(flatten)]
    process: ProcessArgs,
    /// Which agent process this is (0-based); with `--agents-per-process` it picks the agents.
    #[arg(long)]
    host: usize,
    /// Answer with zero inputs without computing (runtime-overhead benchmarks).
    #[arg(long)]
    null_controller: bool,
}

fn main() {
    let main_ns = swarm_runtime::clock::now_ns();
    let args = Args::parse();
    run_main(&format!("agent process {}", args.host), || {
        run(&args, main_ns)
    });
}

fn run(args: &Args, main_ns: u64) -> Result<()> {
    let p = &args.process;
    let AgentProcess {
        scenario,
        indices,
        ids,
        services,
    } = AgentProcess::open(p, args.host)?;
    let mut host = AgentHost::connect(
        &scenario,
        &services,
        args.host,
        indices,
        args.null_controller,
        p.connect_timeout(),
    )
    .with_context(|| format!("agents {ids:?} could not connect"))?;
    let startup = Startup {
        main_ns,
        connected_ns: swarm_runtime::clock::now_ns(),
    };
    let rt = realtime::apply(&format!("agents-{}", args.host), &p.realtime.request());
    let status_path = HostStatus::path(&p.status_dir, args.host);
    let write_status = |counts: HostCounts, finished: bool| {
        HostStatus {
            schema_version: HOST_STATUS_SCHEMA_VERSION,
            host: args.host,
            agents: ids.clone(),
            realtime: rt.clone(),
            counts,
            finished,
            startup: Some(startup),
        }
        .write(&status_path)
    };
    write_status(host.counts, false)?;
    // The timeout only bounds how long a stop request waits to be seen.
    while !signals::stop_requested() {
        host.serve_once(Duration::from_millis(100));
    }
    write_status(host.counts, true)?;
    Ok(())
}
