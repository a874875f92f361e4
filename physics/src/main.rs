//! The physics process: integrates the true dynamics at a fixed rate and exchanges
//! measurements and commands with the agent processes over iceoryx2. Started by
//! `orchestrator run`; it writes `physics.json` and `timeseries.csv` into `--out`.

use anyhow::{Context, Result};
use clap::Parser;
use physics::liveness::LivenessConfig;
use physics::misses::MISSES_FILE;

/// Warm-up exchanges before the first release: the first pays the cold start, the rest settle.
const WARM_UP_ROUNDS: u32 = 3;
use physics::physics_loop::LoopOutputs;
use physics::ports::PhysicsPorts;
use physics::result::{LoopUsage, PHYSICS_RESULT_SCHEMA_VERSION};
use physics::telemetry::TelemetryConfig;
use physics::DEFAULT_LOCKSTEP_TIMEOUT_MS;
use physics::{Pacing, PhysicsLoop, PhysicsResult, RunStatus};
use std::path::PathBuf;
use std::time::{Duration, Instant};
use swarm_recording::{FlightRecorder, RecordMode, RECORDING_FILE};
use swarm_runtime::clock::now_ns;
use swarm_runtime::ipc::{self, process_agents, RunServices};
use swarm_runtime::process::ProcessArgs;
use swarm_runtime::usage::ResourceUsage;
use swarm_runtime::{realtime, signals};

#[derive(Parser, Debug)]
#[command(
    name = "physics",
    version,
    about = "The swarm's fixed-rate physics process (started by `orchestrator run`)."
)]
struct Args {
    #[command(flatten)]
    process: ProcessArgs,
    /// Folder for physics.json and timeseries.csv.
    #[arg(long)]
    out: PathBuf,
    /// Wait for every command each tick instead of keeping wall-clock time.
    #[arg(long)]
    lockstep: bool,
    /// Command deadline after each tick's release, in microseconds (default: half the period).
    #[arg(long)]
    deadline_us: Option<u64>,
    /// Sleep until this many microseconds before each release, then spin to it (0: no spin).
    #[arg(long, default_value_t = 0)]
    spin_us: u64,
    /// Lockstep: how long to wait for an agent before it misses the tick, in milliseconds.
    #[arg(long, default_value_t = DEFAULT_LOCKSTEP_TIMEOUT_MS)]
    lockstep_timeout_ms: u64,
    /// Seconds between entries of the interval log `latency-intervals.hlog`.
    #[arg(long, default_value_t = 10.0)]
    interval_s: f64,
    /// Misses in a row after which an agent is braked to a safe stop.
    #[arg(long, default_value_t = 100)]
    safe_stop_after: u32,
    /// Write recording.mcap into `--out`: `full`, or `blackbox=<N>s` for the N seconds around
    /// each fault.
    #[arg(long)]
    record: Option<RecordMode>,
    /// The scenario file as its author wrote it, which a recording attaches; default:
    /// `--scenario` (the orchestrator hands over a JSON copy there, quicker to parse).
    #[arg(long)]
    scenario_text: Option<std::path::PathBuf>,
    /// Serve the run live over the Foxglove WebSocket protocol at this loopback address.
    #[arg(long)]
    live: Option<std::net::SocketAddr>,
    /// Frames per second of wall time the live view sends.
    #[arg(long, default_value_t = 30.0)]
    live_rate_hz: f64,
    /// Milliseconds between rewrites of `.run/liveness.bin`, which the supervisor reads to
    /// find hung agent processes (1 to 1000).
    #[arg(long, default_value_t = 20, value_parser = clap::value_parser!(u64).range(1..=1000))]
    liveness_every_ms: u64,
}

fn main() {
    let args = Args::parse();
    ipc::quiet_logging();
    signals::install_stop_handler();
    // Never outlive the orchestrator: an orphaned physics would tick on alone (for an hour in a
    // soak, perhaps under SCHED_FIFO) and disturb the next run.
    signals::exit_with_parent();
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
    let p = &args.process;
    let scenario = swarm_runtime::files::read_validated_scenario(&p.scenario)?;
    let n = scenario.agents.len();
    let per_process = p.agents_per_process();
    let shape = p.shape(n);
    let services = RunServices::new(&p.run_id, shape)?;
    let ids = scenario.ids();
    let result_path = args.out.join("physics.json");

    let processes: Vec<_> = (0..shape.processes)
        .map(|h| process_agents(n, per_process, h))
        .collect();
    let ports = PhysicsPorts::create(&services, &processes)?;
    let process_of: Vec<usize> = processes
        .iter()
        .enumerate()
        .flat_map(|(h, agents)| agents.clone().map(move |_| h))
        .collect();
    let period_ns = scenario.period_ns();
    let pacing = Pacing::new(
        args.lockstep,
        args.deadline_us,
        args.spin_us,
        args.lockstep_timeout_ms,
        period_ns,
        scenario.simulation.actuation,
    );
    let steps = scenario.steps();
    // Built before the real-time settings, so the recorder thread it starts keeps normal
    // priority and no pinning: it must never compete with the loop on its core.
    let telemetry = telemetry_config(args, &scenario);
    let flight = flight_recorder(args, &scenario)?;
    let mut physics = PhysicsLoop::new(
        &scenario,
        ports,
        per_process,
        pacing,
        args.safe_stop_after,
        LoopOutputs {
            telemetry: Some(telemetry),
            liveness: Some(LivenessConfig {
                path: p.status_dir.join(physics::liveness::LIVENESS_FILE),
                every: Duration::from_millis(args.liveness_every_ms),
            }),
            csv: Some(args.out.join("timeseries.csv")),
            flight,
            misses: Some(p.status_dir.join(MISSES_FILE)),
            live: match args.live {
                Some(address) => Some(swarm_live::LiveView::start(
                    &scenario,
                    &swarm_live::LiveOptions {
                        address,
                        rate_hz: args.live_rate_hz,
                    },
                )?),
                None => None,
            },
        },
    )?;
    let rt = realtime::apply("physics", &p.realtime.request());
    if let Err(e) = physics.wait_for_agents(
        &ids,
        &process_of,
        p.connect_timeout(),
        signals::stop_requested,
    ) {
        let missing = e.missing.iter().map(|(id, _)| *id).collect();
        PhysicsResult::startup_failed(e.to_string(), missing, rt).write(&result_path)?;
        eprintln!("physics: {e}");
        return Ok(RunStatus::StartupFailed);
    }
    // Before the marker: the probe's window and every count start after the warm-up.
    let warmed = physics.warm_up(WARM_UP_ROUNDS);
    if warmed < WARM_UP_ROUNDS {
        eprintln!("physics: {warmed} of {WARM_UP_ROUNDS} warm-up rounds answered by every agent process in time");
    }
    let marker = p.status_dir.join("physics-started");
    std::fs::write(&marker, b"").with_context(|| format!("cannot write {}", marker.display()))?;

    let started = Instant::now();
    let (loop_start_ns, before) = (now_ns(), ResourceUsage::of_self());
    let status = physics.run(steps);
    let loop_wall_time_s = started.elapsed().as_secs_f64();
    let loop_cpu_s = ResourceUsage::of_self().cpu_s - before.cpu_s;
    let mut done = physics.finish()?;
    // Published until physics.json is written: the supervisor sees each stage's progress.
    let (board, liveness) = (done.liveness.clone(), done.liveness_writer.take());
    if let Some(e) = done.recording_error {
        return Err(e.into());
    }
    let mut result = finished_result(done, status, pacing, period_ns, steps, rt, loop_wall_time_s);
    result.usage = Some(LoopUsage {
        loop_start_ns,
        loop_cpu_s,
        peak_rss_kib: ResourceUsage::of_self().peak_rss_kib,
    });
    board.advance();
    result.write(&result_path)?;
    drop(liveness);
    Ok(status)
}

/// Live telemetry and liveness, written by the recorder thread.
fn telemetry_config(args: &Args, scenario: &swarm_model::Scenario) -> TelemetryConfig {
    let p = &args.process;
    let dt = scenario.simulation.dt;
    TelemetryConfig {
        status_path: p.status_dir.join("status.json"),
        log_path: args.out.join("latency-intervals.hlog"),
        status_every_ticks: scenario.ticks_per_second(),
        interval_ticks: ((args.interval_s / dt).round() as u64).max(1),
        dt,
    }
}

/// `recording.mcap`, with `--record`.
fn flight_recorder(
    args: &Args,
    scenario: &swarm_model::Scenario,
) -> Result<Option<FlightRecorder>> {
    let p = &args.process;
    Ok(match args.record {
        Some(mode) => {
            let file = args.scenario_text.as_ref().unwrap_or(&p.scenario);
            let text = std::fs::read_to_string(file)
                .with_context(|| format!("cannot read {}", file.display()))?;
            let run = if args.lockstep {
                "lockstep"
            } else {
                "realtime"
            };
            let path = args.out.join(RECORDING_FILE);
            Some(FlightRecorder::create(&path, scenario, &text, mode, run)?)
        }
        None => None,
    })
}

/// `physics.json` of a run that ran its loop, from what the loop finished with.
fn finished_result(
    done: physics::Finished,
    status: RunStatus,
    pacing: Pacing,
    period_ns: u64,
    steps: u64,
    rt: swarm_runtime::realtime::RealtimeReport,
    loop_wall_time_s: f64,
) -> PhysicsResult {
    let recording = done.flight.map(|(stats, error)| {
        if let Some(e) = error {
            eprintln!("physics: {}", swarm_model::errors::DisplayChain(&e));
        }
        stats
    });
    PhysicsResult {
        schema_version: PHYSICS_RESULT_SCHEMA_VERSION,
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
        recording,
        misses_error: done.misses_error.map(|e| {
            eprintln!("physics: misses.csv is incomplete: {e}");
            e.to_string()
        }),
        usage: None,
    }
}
