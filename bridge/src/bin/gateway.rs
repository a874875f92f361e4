//! A gateway process: on the physics host, stands in for one remote agent process (see
//! `bridge::gateway`). Started by `orchestrator run` in place of `agent --process <h>`, with the
//! same flags and the run's link endpoint; restarted like it.

use agent::process::{run_main, AgentProcess};
use agent::server::wake_timeout;
use agent::status::{ProcessStatus, Startup, PROCESS_STATUS_SCHEMA_VERSION};
use anyhow::{Context, Result};
use bridge::credentials::GatewaySecrets;
use bridge::gateway::{self, GatewayPlan, LinkStatus};
use bridge::link::LinkSecurity;
use bridge::seal::ClaimSecret;
use clap::Parser;
use std::path::PathBuf;
use std::time::Duration;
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
    #[arg(long = "process")]
    index: usize,
    /// The run's Zenoh router, as this host reaches it (e.g. tls/127.0.0.1:7447).
    #[arg(long)]
    link: String,
    /// The file of this gateway's claim secret and link credentials, written by the run
    /// readable by its owner only.
    #[arg(long)]
    link_secrets: PathBuf,
}

fn main() {
    let main_ns = swarm_runtime::clock::now_ns();
    let args = Args::parse();
    run_main(&format!("gateway of agent process {}", args.index), || {
        run(&args, main_ns)
    });
}

fn run(args: &Args, main_ns: u64) -> Result<()> {
    let p = &args.process;
    let AgentProcess {
        ids,
        services,
        scenario,
        ..
    } = AgentProcess::open(p, args.index)?;
    let status_path = ProcessStatus::path(&p.status_dir, args.index);
    let secrets = GatewaySecrets::read(&args.link_secrets)?;
    let secret = ClaimSecret::from_hex(&secrets.claim_secret)
        .with_context(|| format!("{} holds no claim secret", args.link_secrets.display()))?;
    let security = match secrets.credentials {
        Some(credentials) => LinkSecurity::Tls {
            credentials: Box::new(credentials),
            access: None,
        },
        None => LinkSecurity::Insecure,
    };
    let mut rt = None;
    let write_status = |rt: &realtime::RealtimeReport, link: &LinkStatus, startup, finished| {
        ProcessStatus {
            schema_version: PROCESS_STATUS_SCHEMA_VERSION,
            process: args.index,
            agents: ids.clone(),
            realtime: rt.clone(),
            counts: link.serve_counts(),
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
        let report = realtime::apply(&format!("gateway-{}", args.index), &p.realtime.request());
        let _ = write_status(&report, &LinkStatus::default(), Some(startup), false);
        rt = Some((report, startup));
    };
    let status = gateway::run(GatewayPlan {
        services: &services,
        run_id: &p.run_id,
        process: args.index,
        agents: ids.clone(),
        endpoint: &args.link,
        security: &security,
        secret,
        connect_timeout: p.connect_timeout(),
        wake_timeout: wake_timeout(Duration::from_secs_f64(scenario.simulation.dt)),
        status_dir: &p.status_dir,
        on_connected: &mut on_connected,
        stop: &signals::stop_requested,
    })?;
    if let Some((report, startup)) = rt {
        write_status(&report, &status, Some(startup), true)?;
    }
    Ok(())
}
