//! The one check of a run against its [`Limits`], for `run` and `soak` alike.

pub use crate::contract::soak::Limits;

use crate::contract::ending::RunKind;
use crate::contract::soak::ProcessTrend;
use crate::runner::RunOutcome;

/// Every limit `outcome` breaks, in words naming the flag; empty when it passed. `trends` are
/// a soak's memory samples (`None` for a run, which takes none).
pub fn violations(
    limits: &Limits,
    outcome: &RunOutcome,
    trends: Option<&[ProcessTrend]>,
) -> Vec<String> {
    let mut failures = Vec::new();
    if let Some(why) = outcome.run_failure() {
        failures.push(format!("{why}; report.json says what was recorded"));
    }
    let counts = &outcome.result.counts;
    let pct = 100.0 * counts.stalled_ticks as f64 / counts.ticks.max(1) as f64;
    if outcome.report.run == RunKind::RunRealtime && pct > limits.max_coasted_pct {
        failures.push(format!(
            "physics coasted {} of {} ticks ({pct:.1} %, more than --max-coasted-pct {}): this machine could not keep the tick of {} us, so the run is not the real-time run it claims; run it with --mode lockstep, or at a longer dt",
            counts.stalled_ticks,
            counts.ticks,
            limits.max_coasted_pct,
            outcome.result.period_ns / 1000
        ));
    }
    let misses = outcome.deadline_misses();
    if let Some(max) = limits.max_deadline_misses.filter(|&max| misses > max) {
        failures.push(format!(
            "{misses} deadline misses, more than --max-deadline-misses {max}"
        ));
    }
    let runtime = outcome.report.runtime.as_ref();
    let charged = runtime.map_or(0, |rt| rt.misses.runtime);
    if let Some(max) = limits.max_runtime_misses.filter(|&max| charged > max) {
        failures.push(format!(
            "{charged} misses caused by the runtime, more than --max-runtime-misses {max}; misses.csv lists each with its cause"
        ));
    }
    let margin = runtime.and_then(|rt| rt.margin.as_ref());
    if let Some(m) = margin.filter(|m| limits.require_margin && m.max_exceeded()) {
        failures.push(format!(
            "--require-margin: the worst control-loop latency needs {:.4} m of sensing margin, more than delta_safe = {} m (report.json runtime.margin has each follower)",
            m.worst()[2],
            m.delta_safe
        ));
    }
    if let (Some(max), Some(trends)) = (limits.max_rss_growth_pct, trends) {
        for t in trends.iter().filter(|t| t.rss_growth_pct > max) {
            failures.push(format!(
                "{} resident memory grew {:.1} % ({} -> {} KiB), more than --max-rss-growth-pct {max}",
                t.process, t.rss_growth_pct, t.first_rss_kib, t.last_rss_kib
            ));
        }
        if trends.is_empty() {
            failures.push(
                "no memory sample was taken: the run was shorter than --status-every-s".into(),
            );
        }
    }
    if let Some(why) = outcome
        .summary
        .safety
        .violation()
        .filter(|_| limits.require_safe)
    {
        failures.push(format!("{why} (--require-safe)"));
    }
    let lost = &outcome.summary.rigidity_lost_intervals;
    if limits.require_rigid && !lost.is_empty() {
        failures.push(format!(
            "rigidity lost {} time(s), first at t = {:.3} s (--require-rigid)",
            lost.len(),
            lost[0][0]
        ));
    }
    if let Some(max) = limits.max_rejoin_ms {
        for r in &outcome.supervision.restarts {
            if let Some(ms) = r.rejoin_ms().filter(|&ms| ms > max) {
                failures.push(format!(
                    "agent process {} rejoined {ms:.1} ms after its {:?}, more than --max-rejoin-ms {max}",
                    r.process, r.kind
                ));
            }
        }
    }
    if let Some(security) = runtime
        .and_then(|rt| rt.remote.as_ref())
        .map(|r| &r.security)
    {
        if security.forged_batches + security.superseded_batches > 0 {
            failures.push(format!(
                "the gateways refused {} forged and {} superseded command batches: someone holds this run's keys who should not, or two remotes served one agent process; see runtime.remote.security in report.json",
                security.forged_batches, security.superseded_batches
            ));
        }
    }
    for process in outcome.unrejoined() {
        failures.push(format!(
            "agent process {process} was restarted but never answered again; see runtime.restarts in report.json"
        ));
    }
    for d in outcome.agent_deaths() {
        failures.push(format!(
            "agent process died: agents {:?} (process {}, {}, {:.2} s after launch); see runtime.faults in report.json",
            d.agents, d.process, d.status, d.after_s
        ));
    }
    failures
}
