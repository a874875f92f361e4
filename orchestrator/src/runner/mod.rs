//! `orchestrator run` as a library call: validate, launch, supervise, then turn what physics
//! and the agent processes left into the run's report and latency outputs.

pub mod bench;
mod checks;
pub mod limits;
mod link;
mod outputs;
pub mod recorded;
pub mod soak;

use crate::analysis::latency::LatencySet;
use crate::analysis::margin::MarginReport;
use crate::analysis::misses::MissAccount;
use crate::contract::ending::{RunEnding, RunKind, SummarySource};
use crate::contract::floor::CoreFloor;
use crate::contract::misses::MissSplit;
use crate::contract::remote::RemoteReport;
use crate::contract::report::{
    Completion, FaultReport, PhysicsUsage, ProcessCounts, RealtimeSection, RestartPolicyReport,
    RunReport, RuntimeReport,
};
use crate::processes::chaos::{Chaos, ChaosSpec};
use crate::processes::floor::{run_cores, FloorProbe, ProbeWindow};
use crate::processes::launch::{default_bin_dir, AgentDeath, LaunchError, LaunchPlan};
use crate::processes::remote::RemoteRun;
use crate::processes::remote::RemoteSetupError;
use crate::processes::supervise::{
    launch_and_supervise, Restart, RestartPolicy, RunView, Supervision,
};
pub use crate::runner::outputs::read_series;
use crate::runner::outputs::{ended, physics_died, read_process_statuses, write_outputs};
use physics::misses::MISSES_FILE;
use physics::{PhysicsResult, RunStatus};
use std::path::{Path, PathBuf};
use std::time::Duration;
use swarm_model::Scenario;
use swarm_recording::RecordMode;
use swarm_runtime::files::{write_scenario_handover, FileError, Reservation};
use swarm_runtime::ipc;
use swarm_runtime::ipc::domain::{self, RunDomain};
use swarm_runtime::ipc::IpcError;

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
        let n = available_cores();
        Pinning::Cores {
            physics: 0,
            agents: (0..n).map(|k| (k + 1) % n).collect(),
        }
    }

    /// Every core the plan may put a process on (all of them when nothing is pinned).
    pub fn cores(&self) -> Vec<usize> {
        match self {
            Pinning::Cores { physics, agents } => run_cores(
                Some(*physics),
                &agents.iter().map(|&a| Some(a)).collect::<Vec<_>>(),
            ),
            Pinning::None => run_cores(None, &[]),
        }
    }

    fn physics_core(&self) -> Option<usize> {
        match self {
            Pinning::Cores { physics, .. } => Some(*physics),
            Pinning::None => None,
        }
    }

    fn agent_core(&self, process: usize) -> Option<usize> {
        match self {
            Pinning::Cores { agents, .. } if !agents.is_empty() => {
                Some(agents[process % agents.len()])
            }
            _ => None,
        }
    }
}

/// Agent processes at most when the grouping is automatic, on a machine of `cores` cores.
pub fn auto_process_limit(cores: usize) -> usize {
    cores.max(8)
}

/// The automatic grouping: each agent its own process (a robot's own computer) while they are
/// few; past [`auto_process_limit`], that many processes share the agents evenly. More processes
/// than that on a small machine add a wake-up per tick each and use no more cores.
pub fn auto_agents_per_process(agents: usize, cores: usize) -> usize {
    agents.div_ceil(auto_process_limit(cores)).max(1)
}

/// Agents per process: as asked, or `auto_agents_per_process` on this machine's cores.
fn agents_per_process(agents: usize, asked: Option<usize>) -> usize {
    asked
        .unwrap_or_else(|| auto_agents_per_process(agents, available_cores()))
        .max(1)
}

/// The agent processes that serve the agents `remote` of `scenario`, as `run` would lay them
/// out with `asked` agents per process (`None`: auto).
pub fn remote_processes_of(
    scenario: &Scenario,
    asked: Option<usize>,
    remote: &[u32],
) -> Result<Vec<usize>, RemoteSetupError> {
    let agents = scenario.ids();
    let per_process = agents_per_process(agents.len(), asked);
    let processes = ipc::process_count(agents.len(), per_process);
    crate::processes::remote::remote_processes(&agents, per_process, processes, remote)
}

fn available_cores() -> usize {
    core_affinity::get_core_ids().map_or(1, |c| c.len()).max(1)
}

#[derive(Clone, Debug)]
pub struct RunOptions {
    pub mode: RunMode,
    /// `None`: [`auto_agents_per_process`].
    pub agents_per_process: Option<usize>,
    pub deadline_us: Option<u64>,
    /// Physics spins this long before each release (0: sleeps to it).
    pub spin_us: u64,
    pub safe_stop_after: u32,
    pub connect_timeout: Duration,
    pub pinning: Pinning,
    pub fifo_priority: Option<i32>,
    pub lock_memory: bool,
    pub null_controller: bool,
    /// The agent binary, when not the project's own `agent` beside the orchestrator.
    pub agent_binary: Option<PathBuf>,
    /// The folder of the `physics`, `agent` and `gateway` binaries, when not the
    /// orchestrator's own (or `SWARM_BIN_DIR`).
    pub bin_dir: Option<PathBuf>,
    pub plots: bool,
    /// What a failed agent process leads to.
    pub restart: RestartPolicy,
    /// Faults to inject (soak runs).
    pub chaos: Option<ChaosSpec>,
    /// Write `recording.mcap`.
    pub record: Option<RecordMode>,
    /// Serve the run live (from physics's recorder thread).
    pub live: Option<swarm_live::LiveOptions>,
    /// Agents served on other hosts over Zenoh.
    pub remote: Option<RemoteRun>,
}

impl Default for RunOptions {
    fn default() -> Self {
        RunOptions {
            mode: RunMode::Realtime,
            agents_per_process: None,
            deadline_us: None,
            spin_us: 0,
            safe_stop_after: 100,
            connect_timeout: Duration::from_secs(20),
            pinning: Pinning::default_plan(),
            fifo_priority: None,
            lock_memory: false,
            null_controller: false,
            agent_binary: None,
            bin_dir: None,
            plots: true,
            restart: RestartPolicy::default(),
            chaos: None,
            record: None,
            live: None,
            remote: None,
        }
    }
}

/// A restart not answering this long after its failure counts as failed to rejoin.
const UNREJOINED_AFTER: Duration = Duration::from_secs(3);

/// What a finished run produced.
pub struct RunOutcome {
    pub result: PhysicsResult,
    /// The recorder's summary of the run (also in `result`).
    pub summary: swarm_world::RunSummary,
    pub supervision: Supervision,
    pub latency: LatencySet,
    pub report: RunReport,
    pub files: Vec<String>,
}

impl RunOutcome {
    pub fn deadline_misses(&self) -> u64 {
        self.result.agents.iter().map(|a| a.deadline_misses).sum()
    }

    pub fn agent_deaths(&self) -> &[AgentDeath] {
        &self.supervision.agent_deaths
    }

    /// Why the run itself failed, whatever the agents did: physics died or was stopped from
    /// outside, or an output could not be written.
    pub fn run_failure(&self) -> Option<String> {
        let c = &self.report.completion;
        match self.result.status {
            RunStatus::Died | RunStatus::StartupFailed => return Some(c.ended.to_string()),
            RunStatus::Stopped if !self.supervision.interrupted => {
                return Some(format!(
                    "{} after {} of {} ticks",
                    c.ended, c.ticks, c.ticks_planned
                ))
            }
            _ => {}
        }
        (!c.failed_outputs.is_empty()).then(|| {
            let files: Vec<&str> = c.failed_outputs.iter().map(|f| f.file.as_str()).collect();
            format!("cannot write {}", files.join(", "))
        })
    }

    /// Agent processes restarted but not answering by the end, although their last failure
    /// was long enough before it (a restart in the last seconds may still be starting). A
    /// process whose earlier restart failed again and whose last one rejoined is not among
    /// them.
    pub fn unrejoined(&self) -> Vec<usize> {
        let end = self.supervision.ended_ns;
        let mut last: std::collections::BTreeMap<usize, &Restart> = Default::default();
        for r in &self.supervision.restarts {
            last.insert(r.process, r);
        }
        last.into_values()
            .filter(|r| r.spawned_ns.is_some() && r.first_accepted_ns.is_none())
            .filter(|r| end.saturating_sub(r.failed_ns) > UNREJOINED_AFTER.as_nanos() as u64)
            .map(|r| r.process)
            .collect()
    }
}

fn run_kind(mode: RunMode) -> RunKind {
    match mode {
        RunMode::Realtime => RunKind::RunRealtime,
        RunMode::Lockstep => RunKind::RunLockstep,
    }
}

/// How often the misses are explained while a run goes.
const LIVE_MISSES_EVERY: Duration = Duration::from_millis(500);

/// Runs `scenario` (whose TOML is `scenario_text`) over processes, writing into `out`.
pub fn run_swarm(
    scenario_text: &str,
    scenario: &Scenario,
    out: &Path,
    opts: &RunOptions,
) -> Result<RunOutcome, RunError> {
    run_swarm_monitored(scenario_text, scenario, out, opts, &mut |_| {})
}

/// [`run_swarm`], calling `monitor` while the run goes (see [`RunView`]).
pub fn run_swarm_monitored(
    scenario_text: &str,
    scenario: &Scenario,
    out: &Path,
    opts: &RunOptions,
    monitor: &mut dyn FnMut(&RunView),
) -> Result<RunOutcome, RunError> {
    checks::check_options(opts, scenario.period_ns())?;
    let folder = RunFolder::prepare(out, scenario_text)?;
    let reservation = Reservation::hold(out, report_reserve_bytes(scenario))?;
    // Whatever happens next, the run's hand-over files go.
    let _handover = Handover {
        status_dir: &folder.status_dir,
        physics_json: &folder.physics_json,
    };
    ipc::quiet_logging();
    let stale = domain::remove_stale_domains();
    let plan = launch_plan(scenario, opts, out, &folder)?;
    let run_domain = RunDomain::claim(&plan.run_id).map_err(|source| RunError::Folder {
        action: "claim the run's iceoryx2 domain in",
        path: PathBuf::from(domain::DOMAINS_DIR),
        source,
    })?;
    let link = match &opts.remote {
        Some(r) => Some(link::open_link(
            r,
            &plan,
            scenario_text,
            opts,
            out,
            &folder,
        )?),
        None => None,
    };
    // After iceoryx2's node listing, which registers its own SIGINT/SIGTERM handlers.
    swarm_runtime::signals::install_stop_handler();
    let (supervision, floor) = supervise_probed(&plan, opts, &folder, monitor);
    let remote = link.map(|l| l.finish(&folder.status_dir));
    let supervision = supervision?;
    // Every process is reaped now, so the whole domain goes: the files of the nodes of killed
    // processes and what no node owns (a process killed while it created its node or a
    // service), which iceoryx2's dead-node cleanup would not find.
    let ipc_files = IpcFiles {
        stale,
        left: run_domain.remove(),
    };
    if supervision.aborted_startup {
        let why = format!(
            "{} before every agent connected (its own message is above)",
            describe_deaths(&supervision.agent_deaths)
        );
        return Err(startup_failed(scenario, opts, out, why, reservation));
    }
    let result = match PhysicsResult::read(&folder.physics_json) {
        Ok(result) => result,
        Err(e) => physics_died(scenario, out, &supervision, opts, &e),
    };
    if result.status == RunStatus::StartupFailed {
        let why = result.message.clone();
        return Err(startup_failed(scenario, opts, out, why, reservation));
    }
    let summary = result.summary.clone().unwrap_or_default();
    let accounts = Accounts::of_run(scenario, opts, &plan, &folder, &result, &summary, floor);
    let extras = RuntimeExtras {
        misses: accounts.misses.split.clone(),
        margin: accounts.margin.clone(),
        remote,
        ipc_files,
    };
    let mut report = run_report(
        scenario,
        opts,
        &plan,
        &folder,
        &result,
        &supervision,
        extras,
    );
    reservation.release();
    let files = write_run_files(
        scenario,
        out,
        opts,
        &plan,
        &result,
        &supervision,
        &accounts,
        &mut report,
    )?;
    let set = accounts.set;
    Ok(RunOutcome {
        summary,
        result,
        supervision,
        latency: set,
        report,
        files,
    })
}

/// What the run's records say: every miss explained, the latency set with the floor beside it,
/// and the sensing margin that latency needs.
struct Accounts {
    misses: MissAccount,
    /// How writing `stalls.csv` went.
    stalls: std::io::Result<()>,
    set: LatencySet,
    margin: MarginReport,
}

impl Accounts {
    fn of_run(
        scenario: &Scenario,
        opts: &RunOptions,
        plan: &LaunchPlan,
        folder: &RunFolder,
        result: &PhysicsResult,
        summary: &swarm_world::RunSummary,
        floor: Vec<CoreFloor>,
    ) -> Accounts {
        let raw_misses = folder.status_dir.join(MISSES_FILE);
        let book_misses = result.agents.iter().map(|a| a.deadline_misses).sum();
        let misses = MissAccount::of_run(&raw_misses, plan.run_cores(), &floor, book_misses);
        let stalls = crate::analysis::misses::write_stalls(&floor, &plan.out.join("stalls.csv"));
        let remote_ids = opts
            .remote
            .as_ref()
            .map_or(Vec::new(), |r| r.agents.clone());
        let set = LatencySet::from_result(result)
            .with_floor(floor)
            .with_misses(misses.split.clone())
            .with_transports(&remote_ids);
        let margin = MarginReport::of_run(scenario, summary, &set, &misses.explained, &remote_ids);
        Accounts {
            misses,
            stalls,
            set,
            margin,
        }
    }
}

/// Writes `report.json` first, so that it exists whatever fails after, then every other output
/// (closing the recording), then the report again with what could not be written. Returns the
/// files written.
#[allow(clippy::too_many_arguments)]
fn write_run_files(
    scenario: &Scenario,
    out: &Path,
    opts: &RunOptions,
    plan: &LaunchPlan,
    result: &PhysicsResult,
    supervision: &Supervision,
    accounts: &Accounts,
    report: &mut RunReport,
) -> Result<Vec<String>, RunError> {
    let report_path = out.join("report.json");
    report.write(&report_path)?;
    let title = format!(
        "{}: {} agents, {} agent process(es), {}",
        scenario.name,
        scenario.agents.len(),
        plan.processes(),
        run_kind(opts.mode).name()
    );
    let summary = result.summary.clone().unwrap_or_default();
    let mut files = write_outputs(
        scenario,
        out,
        opts,
        &title,
        result,
        &summary,
        &accounts.set,
        supervision,
        report,
    );
    let misses_csv = accounts.misses.write_csv(&out.join("misses.csv"));
    for (file, written) in [
        ("misses.csv", &misses_csv),
        ("stalls.csv", &accounts.stalls),
    ] {
        match written {
            Ok(()) => files.push(file.into()),
            Err(e) => report.completion.failed(file, e),
        }
    }
    if opts.record.is_some() {
        crate::runner::recorded::close(report, &report_path, out, result.recording.clone())?;
    }
    report.write(&report_path)?;
    Ok(files)
}

/// Why a run of processes could not start or finish.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// A run option cannot hold for this scenario.
    #[error("{flag} is {value}: {rule}")]
    Option {
        flag: &'static str,
        value: String,
        rule: String,
    },
    #[error("cannot {action} {}", path.display())]
    Folder {
        action: &'static str,
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error(transparent)]
    Ipc(#[from] IpcError),
    #[error(transparent)]
    Launch(#[from] LaunchError),
    #[error(transparent)]
    Remote(#[from] RemoteSetupError),
    #[error("start-up failed: {why}")]
    StartupFailed { why: String },
    #[error(transparent)]
    File(#[from] FileError),
}

/// The run's folder, made ready: the scenario written, the hand-over folder empty and no
/// `physics.json` of an earlier run.
struct RunFolder {
    status_dir: PathBuf,
    scenario_path: PathBuf,
    /// What the run's processes read: the scenario as JSON in the hand-over folder, or the file.
    handover_path: PathBuf,
    physics_json: PathBuf,
}

/// Everything a run, sim, soak or bench writes in its output folder, which a run into a folder
/// used before removes first: the folder then holds one run's outputs, never a new report
/// beside an older recording.
pub const RUN_OUTPUTS: &[&str] = &[
    "report.json",
    "latency.json",
    "soak.json",
    "bench.json",
    "bench.md",
    "timeseries.csv",
    "recording.mcap",
    "misses.csv",
    "misses-raw.csv",
    "stalls.csv",
    "trajectories.png",
    "errors.png",
    "latency.png",
    "latency-intervals.hlog",
    "hgrm",
    "link-keys",
];

/// Creates `out`, and removes what an earlier run left there of [`RUN_OUTPUTS`]; other files
/// stay.
pub fn prepare_output_folder(out: &Path) -> Result<(), RunError> {
    let failed = |action: &'static str, path: &Path| {
        let path = path.to_path_buf();
        move |source| RunError::Folder {
            action,
            path,
            source,
        }
    };
    std::fs::create_dir_all(out).map_err(failed("create output folder", out))?;
    for name in RUN_OUTPUTS {
        let path = out.join(name);
        let removed = match std::fs::symlink_metadata(&path) {
            Ok(m) if m.is_dir() => std::fs::remove_dir_all(&path),
            Ok(_) => std::fs::remove_file(&path),
            Err(_) => continue,
        };
        removed.map_err(failed("remove the earlier run's", &path))?;
    }
    Ok(())
}

impl RunFolder {
    fn prepare(out: &Path, scenario_text: &str) -> Result<RunFolder, RunError> {
        let folder = |action: &'static str, path: &Path| {
            let path = path.to_path_buf();
            move |source| RunError::Folder {
                action,
                path,
                source,
            }
        };
        prepare_output_folder(out)?;
        let status_dir = out.join(".run");
        if status_dir.exists() {
            std::fs::remove_dir_all(&status_dir).map_err(folder("clear", &status_dir))?;
        }
        std::fs::create_dir_all(&status_dir).map_err(folder("create", &status_dir))?;
        let scenario_path = out.join("scenario.toml");
        std::fs::write(&scenario_path, scenario_text).map_err(folder("write", &scenario_path))?;
        let json = status_dir.join("scenario.json");
        let handover_path =
            if write_scenario_handover(scenario_text, &json).map_err(folder("write", &json))? {
                json
            } else {
                scenario_path.clone()
            };
        let physics_json = out.join("physics.json");
        let _ = std::fs::remove_file(&physics_json);
        Ok(RunFolder {
            status_dir,
            scenario_path,
            handover_path,
            physics_json,
        })
    }
}

/// Which processes the run starts, where, and how.
fn launch_plan(
    scenario: &Scenario,
    opts: &RunOptions,
    out: &Path,
    folder: &RunFolder,
) -> Result<LaunchPlan, RunError> {
    let agents = scenario.ids();
    let per_process = agents_per_process(agents.len(), opts.agents_per_process);
    let processes = ipc::process_count(agents.len(), per_process);
    let remote_processes = match &opts.remote {
        Some(r) => remote_processes_of(scenario, opts.agents_per_process, &r.agents)?,
        None => Vec::new(),
    };
    let absolute = |path: &PathBuf| path.canonicalize().unwrap_or(path.clone());
    Ok(LaunchPlan {
        scenario_path: absolute(&folder.scenario_path),
        handover_path: absolute(&folder.handover_path),
        run_id: ipc::new_run_id(),
        out: out.to_path_buf(),
        status_dir: folder.status_dir.clone(),
        agents,
        agents_per_process: per_process,
        lockstep: opts.mode == RunMode::Lockstep,
        deadline_us: opts.deadline_us,
        spin_us: opts.spin_us,
        safe_stop_after: opts.safe_stop_after,
        hang_after: opts.restart.hang_after,
        connect_timeout: opts.connect_timeout,
        null_controller: opts.null_controller,
        agent_binary: opts.agent_binary.clone(),
        physics_core: opts.pinning.physics_core(),
        agent_cores: (0..processes).map(|h| opts.pinning.agent_core(h)).collect(),
        fifo_priority: opts.fifo_priority,
        lock_memory: opts.lock_memory,
        bin_dir: match &opts.bin_dir {
            Some(dir) => dir.clone(),
            None => default_bin_dir()?,
        },
        period_ns: scenario.period_ns(),
        record: opts.record,
        live: opts.live,
        link: opts
            .remote
            .as_ref()
            .map(|r| crate::processes::remote::local_endpoint(&r.link)),
        remote_processes,
    })
}

/// Launches and supervises the run with the platform-floor probe on its cores, keeping the
/// live miss split of the monitor's views up to date. Returns the supervision and what each
/// core's probe measured.
fn supervise_probed(
    plan: &LaunchPlan,
    opts: &RunOptions,
    folder: &RunFolder,
    monitor: &mut dyn FnMut(&RunView),
) -> (Result<Supervision, LaunchError>, Vec<CoreFloor>) {
    let probe = FloorProbe::start(
        &run_cores(plan.physics_core, &plan.agent_cores),
        plan.period_ns,
        plan.fifo_priority,
        ProbeWindow {
            from: folder.status_dir.join("physics-started"),
            until: folder.physics_json.clone(),
        },
    );
    let mut live = MissAccount::live(&folder.status_dir.join(MISSES_FILE), plan.run_cores());
    let mut explained_at = std::time::Instant::now();
    let supervision = launch_and_supervise(
        plan,
        &opts.restart,
        opts.chaos.as_ref().map(Chaos::new),
        &mut |view| {
            // The live split is for status lines: twice a second is plenty, where the
            // supervisor polls every 5 ms.
            if explained_at.elapsed() >= LIVE_MISSES_EVERY {
                explained_at = std::time::Instant::now();
                for (core, stall) in probe.live().try_iter() {
                    live.classifier.add_stalls(core, [stall]);
                }
                live.update();
            }
            monitor(&RunView {
                misses: Some(&live.split),
                ..*view
            });
        },
    );
    (supervision, probe.finish())
}

/// `agent process 3 (agents [4]): killed by signal 9; ...`
fn describe_deaths(deaths: &[AgentDeath]) -> String {
    deaths
        .iter()
        .map(|d| {
            format!(
                "agent process {} (agents {:?}): {}",
                d.process, d.agents, d.status
            )
        })
        .collect::<Vec<_>>()
        .join("; ")
}

/// What the runtime section of a report holds besides what physics and the supervisor
/// recorded.
struct RuntimeExtras {
    misses: MissSplit,
    margin: MarginReport,
    remote: Option<RemoteReport>,
    ipc_files: IpcFiles,
}

/// The iceoryx2 files removed around a run.
struct IpcFiles {
    /// Of earlier runs whose supervisor was killed, before this one.
    stale: domain::Removed,
    /// What was left of the run's domain at its end.
    left: domain::Removed,
}

/// `report.json` of a run of processes.
/// Space for the report and its rewrite at the end, held from the start: 512 KiB and 4 KiB an
/// agent, more than a report takes.
pub fn report_reserve_bytes(scenario: &Scenario) -> u64 {
    (512 << 10) + 4096 * scenario.agents.len() as u64
}

/// A run that never got going still leaves its report: how it ended, and why.
fn startup_failed(
    scenario: &Scenario,
    opts: &RunOptions,
    out: &Path,
    why: String,
    reservation: Reservation,
) -> RunError {
    reservation.release();
    let mut report = RunReport::new(
        scenario,
        &swarm_world::RunSummary::default(),
        run_kind(opts.mode),
        0.0,
    );
    report.completion = Completion::new(RunEnding::StartupFailed, 0, scenario.steps());
    report.completion.detail = Some(why.clone());
    match report.write(&out.join("report.json")) {
        Ok(()) => RunError::StartupFailed { why },
        Err(e) => RunError::StartupFailed {
            why: format!("{why}; and {e}"),
        },
    }
}

fn run_report(
    scenario: &Scenario,
    opts: &RunOptions,
    plan: &LaunchPlan,
    folder: &RunFolder,
    result: &PhysicsResult,
    supervision: &Supervision,
    extras: RuntimeExtras,
) -> RunReport {
    let summary = result.summary.clone().unwrap_or_default();
    let mut report = RunReport::new(
        scenario,
        &summary,
        run_kind(opts.mode),
        supervision.wall_time_s,
    );
    report.completion = Completion::new(
        ended(result, supervision),
        result.counts.ticks,
        result.steps_planned,
    );
    if result.status == RunStatus::Died {
        report.completion.summary_source = SummarySource::Timeseries;
    }
    let processes = plan.processes();
    report.runtime = Some(RuntimeReport {
        run_id: plan.run_id.clone(),
        status: result.status,
        interrupted: supervision.interrupted,
        processes: ProcessCounts {
            physics: 1,
            agent_processes: processes,
            agents_per_process: plan.agents_per_process,
        },
        pacing: result.pacing,
        period_ns: result.period_ns,
        ticks: result.counts.ticks,
        ticks_planned: result.steps_planned,
        loop_counts: result.counts,
        loop_wall_time_s: result.loop_wall_time_s,
        physics_usage: result.usage.map(|u| PhysicsUsage {
            startup_s: u.loop_start_ns.saturating_sub(supervision.started_ns) as f64 * 1e-9,
            loop_cpu_pct_of_one_core: 100.0 * u.loop_cpu_s / result.loop_wall_time_s.max(1e-9),
            peak_rss_mib: u.peak_rss_kib as f64 / 1024.0,
        }),
        deadline_misses: result.agents.iter().map(|a| a.deadline_misses).sum(),
        misses: extras.misses,
        rejections: swarm_world::commands::RejectionCounts::total(&result.agents),
        agents: result.agents.clone(),
        faults: FaultReport {
            events: result.faults.clone(),
            events_not_kept: result.faults_not_kept,
            agent_process_deaths: supervision.agent_deaths.clone(),
            agent_processes_killed_at_shutdown: supervision.agents_killed.clone(),
            starved_silences: supervision.starved_silences,
        },
        restart_policy: RestartPolicyReport::of(&opts.restart),
        restarts: supervision.restarts.clone(),
        restart_counts: supervision.restart_counts.clone(),
        realtime: RealtimeSection {
            physics: result.realtime.clone(),
            agent_processes: read_process_statuses(&folder.status_dir, processes),
        },
        stale_iceoryx2_runs_removed: extras.ipc_files.stale.runs,
        stale_iceoryx2_files_removed: extras.ipc_files.stale.files,
        iceoryx2_files_removed_after_run: extras.ipc_files.left.files,
        iceoryx2_unsized_segments_removed: supervision.unsized_segments_removed,
        iceoryx2_files_not_removed: extras.ipc_files.stale.failed + extras.ipc_files.left.failed,
        null_controller: opts.null_controller,
        margin: Some(extras.margin),
        remote: extras.remote,
    });
    report
}

/// The processes' hand-over files (`.run/`, `physics.json`), removed when the run is over,
/// however it ended.
struct Handover<'a> {
    status_dir: &'a Path,
    physics_json: &'a Path,
}

impl Drop for Handover<'_> {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(self.physics_json);
        let _ = std::fs::remove_dir_all(self.status_dir);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn automatic_grouping_keeps_small_swarms_one_per_process_and_caps_the_processes() {
        // The paper's swarms: a process per robot.
        assert_eq!(auto_agents_per_process(8, 2), 1);
        assert_eq!(auto_agents_per_process(1, 2), 1);
        assert_eq!(auto_agents_per_process(0, 2), 1);
        // Past 8 on a small machine: 8 processes share them (the last one less full).
        assert_eq!(auto_agents_per_process(9, 2), 2);
        assert_eq!(auto_agents_per_process(1024, 2), 128);
        assert_eq!(
            ipc::process_count(1000, auto_agents_per_process(1000, 2)),
            8
        );
        // A bigger machine gets a process per core.
        assert_eq!(auto_agents_per_process(1024, 32), 32);
        assert_eq!(auto_agents_per_process(20, 32), 1);
    }
}
