//! `orchestrator run` as a library call: validate, launch, supervise, then turn what physics
//! and the agent processes left into the run's report and latency outputs.

use crate::latency::{self, LatencyReport, LatencySet};
use crate::launch::{
    default_bin_dir, launch_and_supervise, AgentDeath, LaunchPlan, RunView, Supervision,
};
use crate::plots;
use crate::report::{
    AgentProcessStatus, FaultReport, ProcessCounts, RealtimeSection, RunReport, RuntimeReport,
};
use agent::status::HostStatus;
use anyhow::{anyhow, bail, Context, Result};
use physics::{Pacing, PhysicsResult, RunStatus};
use std::path::Path;
use std::time::Duration;
use swarm_model::Scenario;
use swarm_runtime::ipc::{self, Cleanup};

/// How tick times are kept.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, Default)]
pub enum RunMode {
    /// Wall-clock ticks at the scenario's rate, deadlines enforced.
    #[default]
    Realtime,
    /// Physics waits for every command each tick; reproduces `sim` bit for bit.
    Lockstep,
}

/// Where processes run.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Pinning {
    /// Physics on `physics`, agent process `h` on `agents[h % len]`.
    Cores { physics: usize, agents: Vec<usize> },
    /// Leave placement to the scheduler.
    None,
}

impl Pinning {
    /// Physics on core 0; agent processes spread over every core, starting after physics's.
    pub fn default_plan() -> Pinning {
        let n = core_affinity::get_core_ids().map_or(1, |c| c.len()).max(1);
        Pinning::Cores {
            physics: 0,
            agents: (0..n).map(|k| (k + 1) % n).collect(),
        }
    }

    fn physics_core(&self) -> Option<usize> {
        match self {
            Pinning::Cores { physics, .. } => Some(*physics),
            Pinning::None => None,
        }
    }

    fn agent_core(&self, host: usize) -> Option<usize> {
        match self {
            Pinning::Cores { agents, .. } if !agents.is_empty() => {
                Some(agents[host % agents.len()])
            }
            _ => None,
        }
    }
}

#[derive(Clone, Debug)]
pub struct RunOptions {
    pub mode: RunMode,
    pub agents_per_process: usize,
    pub deadline_us: Option<u64>,
    pub safe_stop_after: u32,
    pub connect_timeout: Duration,
    pub pinning: Pinning,
    pub fifo_priority: Option<i32>,
    pub lock_memory: bool,
    pub null_controller: bool,
    pub plots: bool,
}

impl Default for RunOptions {
    fn default() -> Self {
        RunOptions {
            mode: RunMode::Realtime,
            agents_per_process: 1,
            deadline_us: None,
            safe_stop_after: 100,
            connect_timeout: Duration::from_secs(20),
            pinning: Pinning::default_plan(),
            fifo_priority: None,
            lock_memory: false,
            null_controller: false,
            plots: true,
        }
    }
}

/// What a finished run produced.
pub struct RunOutcome {
    pub result: PhysicsResult,
    /// The recorder's summary of the run (also in `result`).
    pub summary: swarm_world::RunSummary,
    pub supervision: Supervision,
    pub latency: LatencySet,
    pub report: RunReport,
    pub cleanup: Cleanup,
    pub files: Vec<String>,
}

impl RunOutcome {
    pub fn deadline_misses(&self) -> u64 {
        self.result.agents.iter().map(|a| a.deadline_misses).sum()
    }

    pub fn agent_deaths(&self) -> &[AgentDeath] {
        &self.supervision.agent_deaths
    }
}

fn mode_name(mode: RunMode) -> &'static str {
    match mode {
        RunMode::Realtime => "run-realtime",
        RunMode::Lockstep => "run-lockstep",
    }
}

/// Runs `scenario` (whose TOML is `scenario_text`) over processes, writing into `out`.
pub fn run_swarm(
    scenario_text: &str,
    scenario: &Scenario,
    out: &Path,
    opts: &RunOptions,
) -> Result<RunOutcome> {
    run_swarm_monitored(scenario_text, scenario, out, opts, &mut |_| {})
}

/// [`run_swarm`], calling `monitor` while the run goes (see [`RunView`]).
pub fn run_swarm_monitored(
    scenario_text: &str,
    scenario: &Scenario,
    out: &Path,
    opts: &RunOptions,
    monitor: &mut dyn FnMut(&RunView),
) -> Result<RunOutcome> {
    std::fs::create_dir_all(out)
        .with_context(|| format!("cannot create output folder {}", out.display()))?;
    let status_dir = out.join(".run");
    if status_dir.exists() {
        std::fs::remove_dir_all(&status_dir)
            .with_context(|| format!("cannot clear {}", status_dir.display()))?;
    }
    std::fs::create_dir_all(&status_dir)
        .with_context(|| format!("cannot create {}", status_dir.display()))?;
    let scenario_path = out.join("scenario.toml");
    std::fs::write(&scenario_path, scenario_text)
        .with_context(|| format!("cannot write {}", scenario_path.display()))?;
    let physics_json = out.join("physics.json");
    let _ = std::fs::remove_file(&physics_json);

    ipc::quiet_logging();
    let cleanup = ipc::remove_dead_nodes()?;
    let agents = scenario.ids();
    let per_process = opts.agents_per_process.max(1);
    let hosts = ipc::host_count(agents.len(), per_process);
    let plan = LaunchPlan {
        scenario_path: scenario_path
            .canonicalize()
            .unwrap_or(scenario_path.clone()),
        run_id: ipc::new_run_id(),
        out: out.to_path_buf(),
        status_dir: status_dir.clone(),
        agents,
        agents_per_process: per_process,
        lockstep: opts.mode == RunMode::Lockstep,
        deadline_us: opts.deadline_us,
        safe_stop_after: opts.safe_stop_after,
        connect_timeout: opts.connect_timeout,
        null_controller: opts.null_controller,
        physics_core: opts.pinning.physics_core(),
        agent_cores: (0..hosts).map(|h| opts.pinning.agent_core(h)).collect(),
        fifo_priority: opts.fifo_priority,
        lock_memory: opts.lock_memory,
        bin_dir: default_bin_dir()?,
    };
    // After iceoryx2's node listing, which registers its own SIGINT/SIGTERM handlers.
    swarm_runtime::signals::install_stop_handler();
    let supervision = launch_and_supervise(&plan, monitor)?;
    // An agent process that was killed left its files; every process is reaped now, so
    // its node reads as dead and is removed here rather than by the next run.
    let after = ipc::remove_dead_nodes()?;
    if supervision.aborted_startup {
        let _ = std::fs::remove_dir_all(&status_dir);
        let who = supervision
            .agent_deaths
            .iter()
            .map(|d| {
                format!(
                    "agent process {} (agents {:?}): {}",
                    d.host, d.agents, d.status
                )
            })
            .collect::<Vec<_>>()
            .join("; ");
        bail!("start-up failed: {who} before every agent connected (its own message is above)");
    }
    let result = PhysicsResult::read(&physics_json).with_context(|| {
        format!(
            "the physics process ended ({}) without its result file",
            crate::launch::describe(supervision.physics_status),
        )
    })?;
    if result.status == RunStatus::StartupFailed {
        let _ = std::fs::remove_dir_all(&status_dir);
        let _ = std::fs::remove_file(&physics_json);
        bail!("start-up failed: {}", result.message);
    }
    let summary = result
        .summary
        .clone()
        .ok_or_else(|| anyhow!("physics.json has no summary"))?;
    let hosts_status = read_host_statuses(&status_dir, hosts);
    let set = LatencySet::from_result(&result);

    let mut files = vec![
        "report.json".to_string(),
        "timeseries.csv".into(),
        "latency.json".into(),
        "latency-intervals.hlog".into(),
    ];
    LatencyReport::new(&result, &set).write(&out.join("latency.json"))?;
    for name in latency::write_all_hgrm(&set, &out.join("hgrm"))? {
        files.push(format!("hgrm/{name}"));
    }
    let deadline_ns = match result.pacing {
        Some(Pacing::Realtime { deadline_ns }) => Some(deadline_ns),
        _ => None,
    };
    if opts.plots {
        let title = format!(
            "{}: {} agents, {} agent process(es), {}",
            scenario.name,
            scenario.agents.len(),
            hosts,
            mode_name(opts.mode)
        );
        latency::plot_latency(&set, &title, deadline_ns, &out.join("latency.png"))
            .context("cannot draw latency.png")?;
        let series = read_series(&out.join("timeseries.csv"))?;
        plots::plot_trajectories(scenario, &series, &summary, &out.join("trajectories.png"))
            .context("cannot draw trajectories.png")?;
        plots::plot_errors(scenario, &series, &summary, &out.join("errors.png"))
            .context("cannot draw errors.png")?;
        files.extend([
            "latency.png".into(),
            "trajectories.png".into(),
            "errors.png".into(),
        ]);
    }

    let mut report = RunReport::new(
        scenario,
        &summary,
        mode_name(opts.mode),
        supervision.wall_time_s,
    );
    report.runtime = Some(RuntimeReport {
        run_id: plan.run_id.clone(),
        status: result.status,
        interrupted: supervision.interrupted,
        processes: ProcessCounts {
            physics: 1,
            agent_processes: hosts,
            agents_per_process: per_process,
        },
        pacing: result.pacing,
        period_ns: result.period_ns,
        ticks: result.counts.ticks,
        ticks_planned: result.steps_planned,
        loop_counts: result.counts,
        loop_wall_time_s: result.loop_wall_time_s,
        deadline_misses: result.agents.iter().map(|a| a.deadline_misses).sum(),
        rejections: swarm_world::commands::RejectionCounts::total(&result.agents),
        agents: result.agents.clone(),
        faults: FaultReport {
            events: result.faults.clone(),
            events_not_kept: result.faults_not_kept,
            agent_process_deaths: supervision.agent_deaths.clone(),
            agent_processes_killed_at_shutdown: supervision.agents_killed.clone(),
        },
        realtime: RealtimeSection {
            physics: result.realtime.clone(),
            agent_processes: hosts_status,
        },
        stale_iceoryx2_nodes_removed: cleanup.removed,
        stale_iceoryx2_nodes_not_removed: cleanup.failed,
        dead_iceoryx2_nodes_removed_after_run: after.removed,
        null_controller: opts.null_controller,
    });
    report.write(&out.join("report.json"))?;
    let _ = std::fs::remove_file(&physics_json);
    let _ = std::fs::remove_dir_all(&status_dir);
    Ok(RunOutcome {
        summary,
        result,
        supervision,
        latency: set,
        report,
        cleanup,
        files,
    })
}

fn read_host_statuses(dir: &Path, hosts: usize) -> Vec<AgentProcessStatus> {
    (0..hosts)
        .map(|h| match HostStatus::read(&HostStatus::path(dir, h)) {
            Ok(status) => AgentProcessStatus::Reported(status),
            Err(e) => AgentProcessStatus::Missing {
                host: h,
                missing: format!("{:#}", anyhow::Error::new(e)),
            },
        })
        .collect()
}

/// Reads `timeseries.csv` back (for the plots).
pub fn read_series(path: &Path) -> Result<swarm_world::TimeSeries> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    let mut lines = text.lines();
    let columns = lines
        .next()
        .ok_or_else(|| anyhow!("{} is empty", path.display()))?
        .split(',')
        .map(str::to_string)
        .collect();
    let rows = lines
        .map(|l| {
            l.split(',')
                .map(|v| {
                    v.parse::<f64>()
                        .map_err(|e| anyhow!("{}: {v:?}: {e}", path.display()))
                })
                .collect()
        })
        .collect::<Result<Vec<Vec<f64>>>>()?;
    Ok(swarm_world::TimeSeries { columns, rows })
}
