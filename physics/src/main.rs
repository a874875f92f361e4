//! The physics process: integrates the true dynamics at a fixed rate and exchanges
//! measurements and commands with the agent processes over iceoryx2. Started by
//! `orchestrator run`; it writes `physics.json` and `timeseries.csv` into `--out`.

use anyhow::{Context, Result};
use clap::Parser;
use physics::runtime::ports::PhysicsPorts;
use physics::runtime::telemetry::TelemetryConfig;
use physics::runtime::{Pacing, PhysicsLoop, PhysicsResult, RunStatus};
use std::path::PathBuf;
use std::time::{Duration, Instant};
use swarm_model::ipc::{self, host_agents, host_count, RunServices, RunShape};
use swarm_model::realtime::{self, RealtimeArgs};
use swarm_model::Scenario;

#[derive(Parser, Debug)]
#[command(
    name = "physics",
    version,
    about = "The swarm's fixed-rate physics process (started by `orchestrator run`)."
)]
struct Args {
    /// Validated scenario TOML.
    #[arg(long)]
    scenario: PathBuf,
    /// Per-run identifier: the prefix of every service of the run.
    #[arg(long)]
    run_id: String,
    /// Folder for physics.json and timeseries.csv.
    #[arg(long)]
    out: PathBuf,
    /// Folder for the start-up marker `physics-started` (written once every agent connected).
    #[arg(long)]
    status_dir: PathBuf,
    /// Agent controllers per agent process.
    #[arg(long, default_value_t = 1)]
    agents_per_process: usize,
    /// Wait for every command each tick instead of keeping wall-clock time.
    #[arg(long)]
    lockstep: bool,
    /// Command deadline after each tick's release, in microseconds (default: half the period).
    #[arg(long)]
    deadline_us: Option<u64>,
    /// Lockstep: how long to wait for an agent before it misses the tick, in milliseconds.
    #[arg(long, default_value_t = 2000)]
    lockstep_timeout_ms: u64,
    /// Seconds between entries of the interval log `latency-intervals.hlog`.
    #[arg(long, default_value_t = 10.0)]
    interval_s: f64,
    /// Misses in a row after which an agent is braked to a safe stop.
    #[arg(long, default_value_t = 100)]
    safe_stop_after: u32,
    /// How long to wait for every agent to connect, in milliseconds.
    #[arg(long, default_value_t = 20_000)]
    connect_timeout_ms: u64,
    #[command(flatten)]
    realtime: RealtimeArgs,
}

fn main() {
    let args = Args::parse();
    ipc::quiet_logging();
    swarm_model::signals::install_stop_handler();
    match run(&args) {
        Ok(RunStatus::StartupFailed) => std::process::exit(3),
        Ok(_) => {}
        Err(e) => {
            eprintln!("physics: {e:#}");
            std::process::exit(1);
        }
    }
}

fn run(args: &Args) -> Result<RunStatus> {
    let scenario = Scenario::from_path(&args.scenario)?;
    let n = scenario.agents.len();
    let per_process = args.agents_per_process.max(1);
    let hosts = host_count(n, per_process);
    let services = RunServices::new(&args.run_id, RunShape { agents: n, hosts })?;
    let ids = scenario.ids();
    let result_path = args.out.join("physics.json");

    let ports = PhysicsPorts::create(&services, &ids)?;
    let host_of: Vec<usize> = (0..hosts)
        .flat_map(|h| host_agents(n, per_process, h).map(move |_| h))
        .collect();
    let period_ns = (scenario.simulation.dt * 1e9).round() as u64;
    let pacing = if args.lockstep {
        Pacing::Lockstep {
            timeout_ns: args.lockstep_timeout_ms * 1_000_000,
        }
    } else {
        Pacing::Realtime {
            deadline_ns: args.deadline_us.map_or(period_ns / 2, |us| us * 1000),
        }
    };
    let steps = scenario.steps();
    // Built before the real-time settings, so the recorder thread it starts keeps normal
    // priority and no pinning: it must never compete with the loop on its core.
    let dt = scenario.simulation.dt;
    let telemetry = TelemetryConfig {
        status_path: args.status_dir.join("status.json"),
        log_path: args.out.join("latency-intervals.hlog"),
        status_every_ticks: ((1.0 / dt).round() as u64).max(1),
        interval_ticks: ((args.interval_s / dt).round() as u64).max(1),
        dt,
    };
    let mut physics = PhysicsLoop::new(
        &scenario,
        ports,
        per_process,
        pacing,
        args.safe_stop_after,
        Some(telemetry),
        Some(args.out.join("timeseries.csv")),
    );
    let rt = realtime::apply("physics", &args.realtime.request());
    let timeout = Duration::from_millis(args.connect_timeout_ms);
    if let Err(e) = physics.wait_for_agents(
        &ids,
        &host_of,
        timeout,
        swarm_model::signals::stop_requested,
    ) {
        let missing = e.missing.iter().map(|(id, _)| *id).collect();
        PhysicsResult::startup_failed(e.to_string(), missing, rt)
            .write(&result_path)
            .with_context(|| format!("cannot write {}", result_path.display()))?;
        eprintln!("physics: {e}");
        return Ok(RunStatus::StartupFailed);
    }
    let marker = args.status_dir.join("physics-started");
    std::fs::write(&marker, b"").with_context(|| format!("cannot write {}", marker.display()))?;

    let started = Instant::now();
    let status = physics.run(steps);
    let loop_wall_time_s = started.elapsed().as_secs_f64();
    let done = physics.finish();

    if let Some(e) = &done.csv_error {
        anyhow::bail!("{e}");
    }
    PhysicsResult {
        status,
        message: String::new(),
        missing_agents: Vec::new(),
        pacing: Some(pacing),
        period_ns,
        steps_planned: steps,
        counts: done.counts,
        summary: Some(done.summary),
        agents: done.book.counts.clone(),
        faults: done.book.faults.clone(),
        faults_not_kept: done.book.faults_not_kept,
        realtime: rt,
        histograms: done.latency.export(),
        loop_wall_time_s,
    }
    .write(&result_path)
    .with_context(|| format!("cannot write {}", result_path.display()))?;
    Ok(status)
}
