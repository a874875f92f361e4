//! The run's report: `report.json` for machines and a short table for people.

use physics::RunSummary;
use serde_json::{json, Map, Value};
use std::fmt::Write as _;
use swarm_model::geometry::LOG10_DET_FLOOR;
use swarm_model::scenario::{DynamicsKind, QpSolverKind};
use swarm_model::Scenario;

fn dynamics_name(d: DynamicsKind) -> &'static str {
    match d {
        DynamicsKind::DoubleIntegrator => "double-integrator",
        DynamicsKind::DifferentialDrive => "differential-drive",
    }
}

fn solver_name(s: QpSolverKind) -> &'static str {
    match s {
        QpSolverKind::Clarabel => "clarabel",
        QpSolverKind::Projection => "projection",
    }
}

/// The report as JSON. `run` names how it was produced (`sim`, ...).
pub fn report_json(
    scenario: &Scenario,
    summary: &RunSummary,
    run: &str,
    wall_time_s: f64,
) -> Value {
    let dt = scenario.simulation.dt;
    let mut references = Map::new();
    let mut levels = Map::new();
    for a in &scenario.agents {
        if let Some(r) = a.references {
            references.insert(a.id.to_string(), json!(r.ids));
            levels.insert(a.id.to_string(), json!(r.level));
        }
    }
    let mut mode_switches = Map::new();
    let mut followers = Map::new();
    for f in &summary.followers {
        mode_switches.insert(f.id.to_string(), json!(f.mode_switches));
        followers.insert(
            f.id.to_string(),
            json!({
                "mode_switches": f.mode_switches,
                "rigidity_mode_s": f.rigidity_mode_ticks as f64 * dt,
                "stale_reference_s": f.stale_reference_ticks as f64 * dt,
                "target_fallback_ticks": f.target_fallback_ticks,
                "qp": { "solves": f.qp.solves, "active": f.qp.active, "degenerate": f.qp.degenerate },
            }),
        );
    }
    let agents: Vec<Value> = scenario
        .agents
        .iter()
        .map(|a| json!({ "id": a.id, "role": if a.is_leader() { "leader" } else { "follower" }, "dynamics": dynamics_name(a.dynamics) }))
        .collect();
    json!({
        "scenario": scenario.name,
        "description": scenario.description,
        "run": run,
        "duration_s": summary.final_time,
        "dt_s": dt,
        "ticks": summary.ticks,
        "agents": agents,
        "rigidity_maintenance": scenario.controller.rigidity_maintenance,
        "qp_solver": solver_name(scenario.controller.qp_solver),
        "sensing_range": scenario.sensing.lambda,
        "references": references,
        "levels": levels,
        "final": {
            "formation_error_mean": summary.final_formation_error_mean,
            "bearing_error_mean": summary.final_bearing_error_mean,
        },
        "max_formation_error": summary.max_formation_error,
        "max_agent_formation_error": summary.max_agent_formation_error,
        "min_log10_det_bff": summary.min_log10_det_bff,
        "log10_det_floor": LOG10_DET_FLOOR,
        "rigidity_lost_intervals": summary.rigidity_lost_intervals,
        "reference_link_breaks": summary.reference_link_breaks.iter()
            .map(|b| json!({ "follower": b.follower, "reference": b.reference, "t": b.t }))
            .collect::<Vec<_>>(),
        "max_reference_distance": summary.max_reference_distance,
        "mode_switches": mode_switches,
        "followers": followers,
        "qp": { "solves": summary.qp.solves, "active": summary.qp.active, "degenerate": summary.qp.degenerate },
        "wall_time_s": wall_time_s,
    })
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
    let lost: f64 = s.rigidity_lost_intervals.iter().map(|[a, b]| b - a).sum();
    let rows = [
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
            "QP solves / active / degenerate",
            format!("{} / {} / {}", s.qp.solves, s.qp.active, s.qp.degenerate),
        ),
    ];
    for (k, v) in rows {
        let _ = writeln!(out, "  {k:<32} {v}");
    }
    let _ = writeln!(
        out,
        "  {:<9} {:>6} {:>9} {:>12} {:>10} {:>10}",
        "follower", "refs", "switches", "r-mode (s)", "stale (s)", "QP solves"
    );
    let dt = scenario.simulation.dt;
    for f in &s.followers {
        let refs = scenario.agents[scenario.index_of(f.id).expect("follower id")]
            .references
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
