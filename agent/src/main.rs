//! An agent process: hosts one or more agents' controllers (`--agents-per-process`), each
//! seeing only its own local measurements from physics. Started by `orchestrator run`; runs
//! until SIGTERM/SIGINT or until its parent dies.

use agent::host::{AgentHost, HostCounts};
use anyhow::{Context, Result};
use clap::Parser;
use std::path::PathBuf;
use std::time::Duration;
use swarm_model::ipc::{self, host_agents, host_count, RunServices, RunShape};
use swarm_model::realtime::{self, RealtimeArgs, RealtimeReport};
use swarm_model::{signals, Scenario};

#[derive(Parser, Debug)]
#[command(
    name = "agent",
    version,
    about = "An agent controller process of the swarm (started by `orchestrator run`)."
)]
struct Args {
    /// Validated scenario TOML.
    #[arg(long)]
    scenario: PathBuf,
    /// Per-run identifier: the prefix of every service of the run.
    #[arg(long)]
    run_id: String,
    /// Which agent process this is (0-based); with `--agents-per-process` it picks the agents.
    #[arg(long)]
    host: usize,
    #[arg(long, default_value_t = 1)]
    agents_per_process: usize,
    /// Folder for this process's status file (`host-<host>.json`).
    #[arg(long)]
    status_dir: PathBuf,
    /// Answer with zero inputs without computing (runtime-overhead benchmarks).
    #[arg(long)]
    null_controller: bool,
    /// How long to wait for physics's services, in milliseconds.
    #[arg(long, default_value_t = 20_000)]
    connect_timeout_ms: u64,
    #[command(flatten)]
    realtime: RealtimeArgs,
}

/// What the process leaves for the orchestrator.
#[derive(serde::Serialize)]
struct HostStatus<'a> {
    host: usize,
    agents: Vec<u32>,
    realtime: &'a RealtimeReport,
    counts: HostCounts,
    finished: bool,
}

fn main() {
    let args = Args::parse();
    ipc::quiet_logging();
    signals::install_stop_handler();
    signals::exit_with_parent();
    if let Err(e) = run(&args) {
        eprintln!("agent process {}: {e:#}", args.host);
        std::process::exit(1);
    }
}

fn run(args: &Args) -> Result<()> {
    let scenario = Scenario::from_path(&args.scenario)?;
    let n = scenario.agents.len();
    let per_process = args.agents_per_process.max(1);
    let hosts = host_count(n, per_process);
    anyhow::ensure!(
        args.host < hosts,
        "--host {} is out of range: {n} agents at {per_process} per process make {hosts} processes",
        args.host
    );
    let indices = host_agents(n, per_process, args.host);
    let ids: Vec<u32> = indices.clone().map(|i| scenario.agents[i].id).collect();
    let services = RunServices::new(&args.run_id, RunShape { agents: n, hosts })?;
    let mut host = AgentHost::connect(
        &scenario,
        &services,
        args.host,
        indices,
        args.null_controller,
        Duration::from_millis(args.connect_timeout_ms),
    )
    .with_context(|| format!("agents {ids:?} could not connect"))?;
    let rt = realtime::apply(&format!("agents-{}", args.host), &args.realtime.request());
    let status_path = args.status_dir.join(format!("host-{}.json", args.host));
    let write_status = |counts: HostCounts, finished: bool| -> Result<()> {
        let status = HostStatus {
            host: args.host,
            agents: ids.clone(),
            realtime: &rt,
            counts,
            finished,
        };
        std::fs::write(&status_path, serde_json::to_string(&status)?)
            .with_context(|| format!("cannot write {}", status_path.display()))
    };
    write_status(host.counts, false)?;
    // The timeout only bounds how long a stop request waits to be seen.
    while !signals::stop_requested() {
        host.serve_once(Duration::from_millis(100));
    }
    write_status(host.counts, true)
}
