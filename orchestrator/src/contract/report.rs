//! The run's report: `report.json` for machines ([`RunReport`], written and read back through
//! this one type) and a short table for people ([`summary_table`]).

use crate::contract::ending::{RunEnding, RunKind, SummarySource};
use crate::contract::process::AgentDeath;
use crate::contract::restart::{Restart, RestartMode, RestartPolicy};
use agent::status::ProcessStatus;
use physics::{LoopCounts, Pacing, RunStatus};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;
use swarm_model::geometry::LOG10_DET_FLOOR;
use swarm_model::scenario::{Actuation, DynamicsKind, QpSolverKind, Role};
use swarm_model::Scenario;
use swarm_recording::RecordingStats;
use swarm_runtime::files::{read_json, write_json, FileError};
use swarm_runtime::realtime::RealtimeReport;
use swarm_world::commands::{AgentCounts, FaultEvent, RejectionCounts};
use swarm_world::recorder::{LinkBreak, QpCounts, SafetySummary};
use swarm_world::RunSummary;

/// Raised whenever a field of `report.json` changes meaning or is removed.
pub const REPORT_SCHEMA_VERSION: u32 = 2;

/// `report.json`. Every field is documented with its unit in `docs/OUTPUTS.md`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunReport {
    pub schema_version: u32,
    pub scenario: String,
    pub description: String,
    /// How it was produced: `sim`, `run-realtime`, `run-lockstep`.
    pub run: RunKind,
    pub duration_s: f64,
    pub dt_s: f64,
    /// 2 (the plane) or 3 (space): the scenario's `dimension`.
    #[serde(default)]
    pub dimension: swarm_model::Dimension,
    /// When a tick's command acts on the world (`simulation.actuation`).
    #[serde(default)]
    pub actuation: Actuation,
    pub ticks: u64,
    pub agents: Vec<AgentEntry>,
    pub rigidity_maintenance: bool,
    pub qp_solver: QpSolverKind,
    pub sensing_range: f64,
    /// Follower id -> its reference ids `[j1, j2]`.
    pub references: BTreeMap<String, [u32; 2]>,
    /// Follower id -> its level in the reference assignment.
    pub levels: BTreeMap<String, u32>,
    #[serde(rename = "final")]
    pub final_errors: FinalErrors,
    pub max_formation_error: f64,
    pub max_agent_formation_error: f64,
    pub min_log10_det_bff: f64,
    /// Smallest `lambda_min(B_ff)` (the scale-free rigidity margin).
    #[serde(default)]
    pub min_lambda_min_bff: f64,
    pub log10_det_floor: f64,
    /// Time between the rigidity monitor's evaluations (s): `simulation.rigidity_period`.
    #[serde(default)]
    pub rigidity_period_s: f64,
    pub rigidity_lost_intervals: Vec<[f64; 2]>,
    pub reference_link_breaks: Vec<LinkBreak>,
    pub max_reference_distance: f64,
    /// Most neighbours any agent sensed at once, and agent-ticks with more than a measurement
    /// holds (32: the nearest were sent).
    #[serde(default)]
    pub max_neighbours: u32,
    #[serde(default)]
    pub crowded_agent_ticks: u64,
    /// Agent-ticks whose applied input was on the edge of its limit (a bound binding), and
    /// outside it (never, by construction; counted to show it).
    #[serde(default)]
    pub inputs_at_limit: u64,
    #[serde(default)]
    pub inputs_outside_limit: u64,
    /// How close the robots came, and what collision avoidance did.
    #[serde(default)]
    pub safety: SafetySummary,
    /// Follower id -> mode switches.
    pub mode_switches: BTreeMap<String, u64>,
    pub followers: BTreeMap<String, FollowerReport>,
    pub qp: QpCounts,
    pub wall_time_s: f64,
    /// How the run ended and what of it is complete.
    pub completion: Completion,
    /// Only for runs over processes.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub runtime: Option<RuntimeReport>,
    /// Only for recorded runs (`--record`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub recording: Option<RecordingStats>,
}

/// How a run ended and which of its outputs are complete: whatever ended it, the report says.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Completion {
    /// `completed`, `stopped by request`, `physics stopped by a signal from outside`,
    /// `physics died (killed by signal 9)`, ...
    pub ended: RunEnding,
    /// Every planned tick ran and every output was written.
    pub complete: bool,
    pub ticks: u64,
    pub ticks_planned: u64,
    /// Where the figures come from: `recorder` (every tick) or `timeseries` (rebuilt from the
    /// streamed rows after physics died: at the record period's resolution).
    pub summary_source: SummarySource,
    /// Outputs that could not be written, with why.
    pub failed_outputs: Vec<FailedOutput>,
    /// Why the run ended as it did, when it did not complete (a start-up failure's cause).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub detail: Option<String>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FailedOutput {
    pub file: String,
    pub error: String,
}

impl Completion {
    /// A run that ran `ticks` of `ticks_planned` and ended as `ended`.
    pub fn new(ended: RunEnding, ticks: u64, ticks_planned: u64) -> Completion {
        Completion {
            complete: ended == RunEnding::Completed && ticks == ticks_planned,
            ended,
            ticks,
            ticks_planned,
            summary_source: SummarySource::Recorder,
            failed_outputs: Vec::new(),
            detail: None,
        }
    }

    /// Notes an output that could not be written; the run is then incomplete.
    pub fn failed(&mut self, file: &str, error: &dyn std::error::Error) {
        self.complete = false;
        self.failed_outputs.push(FailedOutput {
            file: file.to_string(),
            error: swarm_model::errors::DisplayChain(error).to_string(),
        });
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AgentEntry {
    pub id: u32,
    pub role: Role,
    pub dynamics: DynamicsKind,
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct FinalErrors {
    pub formation_error_mean: f64,
    pub bearing_error_mean: f64,
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct FollowerReport {
    pub mode_switches: u64,
    pub rigidity_mode_s: f64,
    pub stale_reference_s: f64,
    pub target_fallback_ticks: u64,
    pub qp: QpCounts,
}

/// Start-up, CPU and memory of the physics process.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PhysicsUsage {
    /// From the launch of the run's processes to physics's first tick (s): connecting every
    /// agent process and the warm-up rounds.
    pub startup_s: f64,
    /// CPU time of all of physics's threads over its loop, in % of one core of wall time.
    pub loop_cpu_pct_of_one_core: f64,
    /// Its peak resident memory (MiB).
    pub peak_rss_mib: f64,
}

/// `report.json`'s `runtime`: how a run over processes went.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RuntimeReport {
    pub run_id: String,
    pub status: RunStatus,
    /// A stop request (Ctrl-C, SIGTERM) reached the orchestrator.
    pub interrupted: bool,
    pub processes: ProcessCounts,
    pub pacing: Option<Pacing>,
    pub period_ns: u64,
    pub ticks: u64,
    pub ticks_planned: u64,
    #[serde(rename = "loop")]
    pub loop_counts: LoopCounts,
    pub loop_wall_time_s: f64,
    /// What the physics process used; absent when it did not live to say.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub physics_usage: Option<PhysicsUsage>,
    /// Agent-ticks without a valid command by the deadline, over every agent.
    pub deadline_misses: u64,
    /// The same misses by whom they are charged to (`runtime` is the headline) and why.
    #[serde(default)]
    pub misses: crate::contract::misses::MissSplit,
    /// Discarded commands by reason, over every agent.
    pub rejections: RejectionCounts,
    pub agents: Vec<AgentCounts>,
    pub faults: FaultReport,
    pub restart_policy: RestartPolicyReport,
    /// Every agent-process failure during the run, with its rejoin when it was restarted.
    pub restarts: Vec<Restart>,
    /// Restarts per agent process.
    pub restart_counts: Vec<u32>,
    pub realtime: RealtimeSection,
    /// Earlier runs killed with their supervisor whose iceoryx2 files this run removed first.
    pub stale_iceoryx2_runs_removed: usize,
    pub stale_iceoryx2_files_removed: usize,
    /// Files of this run left at its end (a killed process's, including those no node owned:
    /// a process killed while it created its node or a service), removed with its domain.
    pub iceoryx2_files_removed_after_run: usize,
    /// Shared-memory segments that processes killed while creating them left empty, removed
    /// during the run (physics would otherwise block on one).
    pub iceoryx2_unsized_segments_removed: usize,
    /// Files that could not be removed (no permission): what a user must remove by hand.
    pub iceoryx2_files_not_removed: usize,
    pub null_controller: bool,
    /// The sensing margin the measured control-loop latency needs, per follower, beside
    /// `delta_safe`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub margin: Option<crate::contract::margin::MarginReport>,
    /// Only for runs with agents on other hosts: the link and each remote agent process.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub remote: Option<crate::contract::remote::RemoteReport>,
}

/// The restart policy the run had.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct RestartPolicyReport {
    pub mode: RestartMode,
    pub max_restarts: u32,
    pub restart_window_s: f64,
    pub backoff_ms: f64,
    pub hang_after_ms: f64,
}

impl RestartPolicyReport {
    pub fn of(p: &RestartPolicy) -> RestartPolicyReport {
        RestartPolicyReport {
            mode: p.mode,
            max_restarts: p.max_restarts,
            restart_window_s: p.restart_window.as_secs_f64(),
            backoff_ms: p.backoff.as_secs_f64() * 1e3,
            hang_after_ms: p.hang_after.as_secs_f64() * 1e3,
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ProcessCounts {
    pub physics: usize,
    pub agent_processes: usize,
    pub agents_per_process: usize,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FaultReport {
    pub events: Vec<FaultEvent>,
    /// Events past the kept maximum, only counted.
    pub events_not_kept: u64,
    pub agent_process_deaths: Vec<AgentDeath>,
    /// Agent processes that ignored SIGTERM at the end and were killed.
    pub agent_processes_killed_at_shutdown: Vec<usize>,
    /// Silences past `--hang-after` during which the silent process waited for a CPU a quarter
    /// of the time or more: starved by the machine, so given three times the threshold before
    /// being called hung (docs/RUNTIME.md, "Hangs").
    #[serde(default)]
    pub starved_silences: u64,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RealtimeSection {
    pub physics: RealtimeReport,
    pub agent_processes: Vec<AgentProcessStatus>,
}

/// An agent process's status file, or why there is none.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum AgentProcessStatus {
    Reported(ProcessStatus),
    Missing { process: usize, missing: String },
}

impl RunReport {
    /// The report of a run of `scenario` that `summary` condenses; `run` names how it was
    /// produced.
    pub fn new(scenario: &Scenario, summary: &RunSummary, run: RunKind, wall_time_s: f64) -> Self {
        let dt = scenario.simulation.dt;
        let mut references = BTreeMap::new();
        let mut levels = BTreeMap::new();
        for a in &scenario.agents {
            if let Some(r) = a.references {
                references.insert(a.id.to_string(), r.ids);
                levels.insert(a.id.to_string(), r.level);
            }
        }
        let mut mode_switches = BTreeMap::new();
        let mut followers = BTreeMap::new();
        for f in &summary.followers {
            mode_switches.insert(f.id.to_string(), f.mode_switches);
            followers.insert(
                f.id.to_string(),
                FollowerReport {
                    mode_switches: f.mode_switches,
                    rigidity_mode_s: f.rigidity_mode_ticks as f64 * dt,
                    stale_reference_s: f.stale_reference_ticks as f64 * dt,
                    target_fallback_ticks: f.target_fallback_ticks,
                    qp: f.qp,
                },
            );
        }
        RunReport {
            schema_version: REPORT_SCHEMA_VERSION,
            scenario: scenario.name.clone(),
            description: scenario.description.clone(),
            run,
            duration_s: summary.final_time,
            dt_s: dt,
            dimension: scenario.dimension,
            actuation: scenario.simulation.actuation,
            ticks: summary.ticks,
            agents: scenario
                .agents
                .iter()
                .map(|a| AgentEntry {
                    id: a.id,
                    role: a.role,
                    dynamics: a.dynamics,
                })
                .collect(),
            rigidity_maintenance: scenario.controller.rigidity_maintenance,
            qp_solver: scenario.controller.qp_solver,
            sensing_range: scenario.sensing.lambda,
            references,
            levels,
            final_errors: FinalErrors {
                formation_error_mean: summary.final_formation_error_mean,
                bearing_error_mean: summary.final_bearing_error_mean,
            },
            max_formation_error: summary.max_formation_error,
            max_agent_formation_error: summary.max_agent_formation_error,
            min_log10_det_bff: summary.min_log10_det_bff,
            min_lambda_min_bff: summary.min_lambda_min_bff,
            log10_det_floor: LOG10_DET_FLOOR,
            rigidity_period_s: scenario.rigidity_every() as f64 * scenario.simulation.dt,
            rigidity_lost_intervals: summary.rigidity_lost_intervals.clone(),
            reference_link_breaks: summary.reference_link_breaks.clone(),
            max_reference_distance: summary.max_reference_distance,
            max_neighbours: summary.max_neighbours,
            crowded_agent_ticks: summary.crowded_agent_ticks,
            inputs_at_limit: summary.inputs_at_limit,
            inputs_outside_limit: summary.inputs_outside_limit,
            safety: summary.safety.clone(),
            mode_switches,
            followers,
            qp: summary.qp,
            wall_time_s,
            completion: Completion::new(RunEnding::Completed, summary.ticks, scenario.steps()),
            runtime: None,
            recording: None,
        }
    }

    pub fn write(&self, path: &Path) -> Result<(), FileError> {
        write_json(path, "run report", self)
    }

    pub fn read(path: &Path) -> Result<RunReport, FileError> {
        read_json(path, "run report")
    }
}

fn solver_name(s: QpSolverKind) -> &'static str {
    match s {
        QpSolverKind::Clarabel => "clarabel",
        QpSolverKind::Projection => "projection",
    }
}

/// A few lines a person reads at the end of a run.
pub fn summary_table(scenario: &Scenario, s: &RunSummary, wall_time_s: f64) -> String {
    let mut out = String::new();
    let leaders = scenario.agents.iter().filter(|a| a.is_leader()).count();
    let _ = writeln!(
        out,
        "{}: {:.1} s at dt {} s, {} agents ({} leaders), rigidity maintenance {}, QP solver {} ({:.2} s wall)",
        scenario.name,
        s.final_time,
        scenario.simulation.dt,
        scenario.agents.len(),
        leaders,
        if scenario.controller.rigidity_maintenance { "on" } else { "off" },
        solver_name(scenario.controller.qp_solver),
        wall_time_s,
    );
    let rows = summary_rows(scenario, s);
    for (k, v) in rows {
        let _ = writeln!(out, "  {k:<32} {v}");
    }
    follower_rows(&mut out, scenario, s);
    for b in s.reference_link_breaks.iter().take(5) {
        let _ = writeln!(
            out,
            "  link break: follower {} lost reference {} at t = {:.3} s",
            b.follower, b.reference, b.t
        );
    }
    if s.reference_link_breaks.len() > 5 {
        let _ = writeln!(
            out,
            "  ... {} more link breaks in report.json",
            s.reference_link_breaks.len() - 5
        );
    }
    out
}

/// The run's figures, a `(name, value)` row each.
fn summary_rows(scenario: &Scenario, s: &RunSummary) -> [(&'static str, String); 12] {
    let lost: f64 = s.rigidity_lost_intervals.iter().map(|[a, b]| b - a).sum();
    [
        (
            "final formation error (mean)",
            format!("{:.3e} m", s.final_formation_error_mean),
        ),
        (
            "final bearing error (mean)",
            format!("{:.3e}", s.final_bearing_error_mean),
        ),
        (
            "max formation error (mean)",
            format!("{:.4} m", s.max_formation_error),
        ),
        ("min log10|det B_ff|", format!("{:.3}", s.min_log10_det_bff)),
        (
            "rigidity lost",
            if s.rigidity_lost_intervals.is_empty() {
                "never".to_string()
            } else {
                format!(
                    "{} interval(s), {:.2} s in all",
                    s.rigidity_lost_intervals.len(),
                    lost
                )
            },
        ),
        (
            "reference link breaks",
            s.reference_link_breaks.len().to_string(),
        ),
        (
            "max reference distance",
            format!(
                "{:.4} m (lambda {})",
                s.max_reference_distance, scenario.sensing.lambda
            ),
        ),
        (
            "most neighbours sensed",
            format!(
                "{} ({} agent-ticks over the {} a measurement holds)",
                s.max_neighbours,
                s.crowded_agent_ticks,
                swarm_model::messages::MAX_NEIGHBOURS
            ),
        ),
        (
            "inputs at / outside their limit",
            format!(
                "{} / {} agent-ticks",
                s.inputs_at_limit, s.inputs_outside_limit
            ),
        ),
        ("closest two robots", closest_pair(&s.safety)),
        (
            "QP solves / active / degenerate",
            format!("{} / {} / {}", s.qp.solves, s.qp.active, s.qp.degenerate),
        ),
        (
            "QP not converged / infeasible",
            format!(
                "{} / {} (data rejected {})",
                s.qp.not_converged, s.qp.infeasible_in_bounds, s.qp.data_rejected
            ),
        ),
    ]
}

/// One row per follower: its references, switches, time in r-mode, time stale, QP solves.
fn follower_rows(out: &mut String, scenario: &Scenario, s: &RunSummary) {
    let _ = writeln!(
        out,
        "  {:<9} {:>6} {:>9} {:>12} {:>10} {:>10}",
        "follower", "refs", "switches", "r-mode (s)", "stale (s)", "QP solves"
    );
    let dt = scenario.simulation.dt;
    for f in &s.followers {
        let refs = scenario
            .index_of(f.id)
            .and_then(|i| scenario.agents[i].references)
            .map(|r| format!("{},{}", r.ids[0], r.ids[1]))
            .unwrap_or_default();
        let _ = writeln!(
            out,
            "  {:<9} {:>6} {:>9} {:>12.3} {:>10.3} {:>10}",
            f.id,
            refs,
            f.mode_switches,
            f.rigidity_mode_ticks as f64 * dt,
            f.stale_reference_ticks as f64 * dt,
            f.qp.solves
        );
    }
}

/// The summary line of how close the robots came.
fn closest_pair(s: &SafetySummary) -> String {
    let Some(d) = s.min_distance else {
        return "never in range of each other".into();
    };
    let [a, b] = s.min_distance_pair;
    let mut line = format!("{d:.3} m ({a} and {b} at t = {:.2} s)", s.min_distance_time);
    if let Some(contact) = s.contact_distance {
        line += &format!(
            "; {} ticks within two radii ({contact} m), reach relaxed {} / braked {} agent-ticks",
            s.violation_ticks, s.reach_relaxations, s.brakes
        );
    }
    if let Some(d) = s.min_obstacle_distance {
        line += &format!(
            "; nearest an obstacle {d:.3} m (agent {}, obstacles[{}], t = {:.2} s, {} ticks within a radius)",
            s.min_obstacle_agent, s.min_obstacle, s.min_obstacle_time, s.obstacle_violation_ticks
        );
    }
    line
}
