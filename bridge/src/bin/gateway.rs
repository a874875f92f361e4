//! A gateway process: on the physics host, stands in for one remote agent process (see
//! `bridge::gateway`). Started by `orchestrator run` in place of `agent --host <h>`, with the
//! same flags and the run's link endpoint; restarted like it.

use agent::status::{HostStatus, Startup, HOST_STATUS_SCHEMA_VERSION};
use anyhow::Result;
use bridge::gateway::{self, GatewayPlan, LinkStatus};
use clap::Parser;
use swarm_model::Scenario;
use swarm_runtime::ipc::{self, host_agents, RunServices};
use swarm_runtime::process::ProcessArgs;
use swarm_runtime::{realtime, signals};

#[derive(Parser, Debug)]
#[command(
    name = "gateway",
    version,
    about = "Stands in for a remote agent process on the physics host (started by `orchestrator run`)."
)]
struct Args {
    #[command(flatten)]
    process: ProcessArgs,
    /// The agent process this gateway stands in for.
    #[arg(long)]
    host: usize,
    /// The run's Zenoh router, as this host reaches it (e.g. tcp/127.0.0.1:7447).
    #[arg(long)]
    link: String,
}

fn main() {
    let main_ns = swarm_runtime::clock::now_ns();
    let args = Args::parse();
    ipc::quiet_logging();
    signals::install_stop_handler();
    signals::exit_with_parent();
    if let Err(e) = run(&args, main_ns) {
        eprintln!("gateway of agent process {}: {e:#}", args.host);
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
        "--host {} is out of range: the run has {} agent processes",
        args.host,
        shape.hosts
    );
    let ids: Vec<u32> = host_agents(n, p.agents_per_process(), args.host)
        .map(|i| scenario.agents[i].id)
        .collect();
    let services = RunServices::new(&p.run_id, shape)?;
    let status_path = HostStatus::path(&p.status_dir, args.host);
    let mut rt = None;
    let write_status = |rt: &realtime::RealtimeReport, link: &LinkStatus, startup, finished| {
        HostStatus {
            schema_version: HOST_STATUS_SCHEMA_VERSION,
            host: args.host,
            agents: ids.clone(),
            realtime: rt.clone(),
            counts: link.host_counts(),
            finished,
            startup,
        }
        .write(&status_path)
    };
    let mut on_connected = || {
        let startup = Startup {
            main_ns,
            connected_ns: swarm_runtime::clock::now_ns(),
        };
        // The forwarding threads take the run's real-time settings; Zenoh's own, already
        // running, keep normal priority.
        let report = realtime::apply(&format!("gateway-{}", args.host), &p.realtime.request());
        let _ = write_status(&report, &LinkStatus::default(), Some(startup), false);
        rt = Some((report, startup));
    };
    let status = gateway::run(GatewayPlan {
        services: &services,
        run_id: &p.run_id,
        host: args.host,
        agents: ids.clone(),
        endpoint: &args.link,
        connect_timeout: p.connect_timeout(),
        status_dir: &p.status_dir,
        on_connected: &mut on_connected,
        stop: &signals::stop_requested,
    })?;
    if let Some((report, startup)) = rt {
        write_status(&report, &status, Some(startup), true)?;
    }
    Ok(())
}
