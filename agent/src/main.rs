//! An agent process: hosts one or more agents' controllers (`--agents-per-process`), each
//! seeing only its own local measurements from physics. Started by `orchestrator run`; runs
//! until SIGTERM/SIGINT or until its parent dies.

use agent::host::{AgentHost, HostCounts};
use agent::status::{HostStatus, Startup, HOST_STATUS_SCHEMA_VERSION};
use anyhow::{Context, Result};
use clap::Parser;
use std::time::Duration;
use swarm_model::Scenario;
use swarm_runtime::ipc::{self, host_agents, RunServices};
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
    ipc::quiet_logging();
    signals::install_stop_handler();
    signals::exit_with_parent();
    if let Err(e) = run(&args, main_ns) {
        eprintln!("agent process {}: {e:#}", args.host);
        std::process::exit(1);
    }
}

fn run(args: &Args, main_ns: u64) -> Result<()> {
    let p = &args.process;
    let scenario = Scenario::from_path(&p.scenario)?;
    let n = scenario.agents.len();
    let shape = p.shape(n);
    anyhow::ensure!(
        args.host < shape.hosts,
        "--host {} is out of range: {n} agents at {} per process make {} processes",
        args.host,
        p.agents_per_process,
        shape.hosts
    );
    let indices = host_agents(n, p.agents_per_process(), args.host);
    let ids: Vec<u32> = indices.clone().map(|i| scenario.agents[i].id).collect();
    let services = RunServices::new(&p.run_id, shape)?;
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
