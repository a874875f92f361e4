//! The sensing margin a run's measured latency needs, beside the scenario's `delta_safe`.
//!
//! A command is computed from the state sensed at its tick's release and acts until the next
//! command takes over. Over that staleness a reference link's length changes at most at the
//! largest rate the run saw for that follower's links, so the distance it can open is
//! `rate * staleness`. The controller keeps a reference within `R_crit = lambda - delta_safe`
//! by switching to rigidity mode there, so `delta_safe` is what is left for that opening before
//! the link leaves sensing range. Staleness, for a command whose control-loop latency is `L`
//! (tick period `dt`):
//! - `at-sample`: `L + dt` (a robot acts on a command once it has it, until the next one);
//! - `next-tick`: `ceil(L / dt) * dt + dt` (it acts from the first release after it arrived).
//!
//! A missed tick holds the last command: on the `j`-th miss in a row it is staler by `j * dt`
//! than a command that came at the deadline. So each follower's staleness is a histogram over
//! all its ticks: accepted commands at their latency, missed ticks at the deadline plus `j`
//! periods, through a safe stop too (a braked robot no more tracks its references than one
//! acting on a stale command).
//!
//! The bound and its assumptions are in `docs/METHOD.md`, "The margin latency needs".

pub use crate::contract::margin::{transport, AgentMargin, MarginReport};

use crate::analysis::latency::LatencySet;
use crate::analysis::misses::Cause;
use hdrhistogram::Histogram;
use physics::misses::MissRecord;
use swarm_model::scenario::Actuation;
use swarm_model::Scenario;
use swarm_world::RunSummary;

/// The quantiles reported, by name.
const QUANTILES: [(&str, f64); 3] = [("p99", 0.99), ("p99.99", 0.9999), ("max", 1.0)];

/// How long a command of latency `latency_s` stays in force past the state it was computed on.
pub fn staleness(latency_s: f64, period_s: f64, actuation: Actuation) -> f64 {
    match actuation {
        Actuation::AtSample => latency_s + period_s,
        Actuation::NextTick => (latency_s / period_s).ceil().max(1.0) * period_s + period_s,
    }
}

impl MarginReport {
    /// The margin of every follower of a run, from its control-loop histograms, its misses
    /// and its summary. `remote` lists the agents served over Zenoh.
    pub fn of_run(
        scenario: &Scenario,
        summary: &RunSummary,
        set: &LatencySet,
        misses: &[(MissRecord, Cause)],
        remote: &[u32],
    ) -> MarginReport {
        let period_s = scenario.simulation.dt;
        let actuation = scenario.simulation.actuation;
        let delta_safe = scenario.sensing.delta_safe;
        let runs = miss_runs(misses);
        let mut exceeded: [Vec<u32>; 3] = Default::default();
        let agents = summary
            .followers
            .iter()
            .map(|f| {
                let accepted = set
                    .per_agent
                    .iter()
                    .find(|(kind, id, _)| kind == "control_loop" && *id == f.id)
                    .map(|(_, _, h)| h)
                    .filter(|h| !h.is_empty());
                let latency_s = QUANTILES
                    .map(|(_, q)| accepted.map_or(0.0, |h| h.value_at_quantile(q) as f64 * 1e-9));
                let mut stale = Histogram::<u64>::new(3).expect("3 significant digits");
                let ns = |s: f64| (s * 1e9).round().max(1.0) as u64;
                for v in accepted.iter().flat_map(|h| h.iter_recorded()) {
                    let l = v.value_iterated_to() as f64 * 1e-9;
                    let _ = stale.record_n(
                        ns(staleness(l, period_s, actuation)),
                        v.count_at_value() as u64,
                    );
                }
                let mut missed_ticks = 0;
                let mut longest = 0;
                for &(_, deadline_s, n) in runs.iter().filter(|(id, _, _)| *id == f.id) {
                    longest = longest.max(n);
                    let at_deadline = staleness(deadline_s, period_s, actuation);
                    for j in 1..=n {
                        missed_ticks += 1;
                        let _ = stale.record(ns(at_deadline + j as f64 * period_s));
                    }
                }
                let staleness_s = QUANTILES.map(|(_, q)| {
                    if stale.is_empty() {
                        0.0
                    } else {
                        stale.value_at_quantile(q) as f64 * 1e-9
                    }
                });
                let need_m = staleness_s.map(|s| f.max_reference_speed * s);
                for (k, need) in need_m.iter().enumerate() {
                    if *need > delta_safe {
                        exceeded[k].push(f.id);
                    }
                }
                AgentMargin {
                    id: f.id,
                    transport: transport(remote, f.id).to_string(),
                    max_reference_speed: f.max_reference_speed,
                    latency_s,
                    staleness_s,
                    missed_ticks,
                    longest_miss_run: longest,
                    need_m,
                }
            })
            .collect();
        MarginReport {
            delta_safe,
            lambda: scenario.sensing.lambda,
            actuation,
            period_s,
            quantiles: QUANTILES.map(|(name, _)| name.to_string()),
            agents,
            exceeded,
        }
    }

    /// The largest need at each quantile, over the followers.
    pub fn worst(&self) -> [f64; 3] {
        let mut worst = [0.0f64; 3];
        for a in &self.agents {
            for (w, n) in worst.iter_mut().zip(a.need_m) {
                *w = w.max(n);
            }
        }
        worst
    }

    /// A warning line when a need exceeds `delta_safe`, naming the quantile and the agents.
    pub fn warning(&self) -> Option<String> {
        let k = self.exceeded.iter().position(|e| !e.is_empty())?;
        Some(format!(
            "margin: at {} control-loop latency, reference links of agents {:?} can open by up to {:.4} m while a command is stale, more than delta_safe = {} m",
            self.quantiles[k],
            self.exceeded[k],
            self.worst()[k],
            self.delta_safe
        ))
    }

    /// Whether the worst latency seen needs more than `delta_safe` (what `--require-margin`
    /// fails on).
    pub fn max_exceeded(&self) -> bool {
        !self.exceeded[2].is_empty()
    }

    /// One summary line.
    pub fn line(&self) -> String {
        let [p99, p9999, max] = self.worst();
        format!(
            "margin needed by latency (worst follower): {p99:.2e} m at p99, {p9999:.2e} m at p99.99, {max:.2e} m at max, against delta_safe = {} m",
            self.delta_safe
        )
    }
}

/// Each agent's runs of consecutive missed ticks: `(agent, deadline after release (s), ticks)`,
/// adjacent records of one agent merged.
fn miss_runs(misses: &[(MissRecord, Cause)]) -> Vec<(u32, f64, u64)> {
    let mut records: Vec<&MissRecord> = misses.iter().map(|(r, _)| r).collect();
    records.sort_by_key(|r| (r.agent_id, r.tick));
    let mut runs: Vec<(u32, u64, f64, u64)> = Vec::new(); // agent, next tick, deadline, length
    for r in records {
        let deadline_s = r.deadline_ns.saturating_sub(r.release_ns) as f64 * 1e-9;
        match runs.last_mut() {
            Some(run) if run.0 == r.agent_id && run.1 == r.tick => {
                run.1 = r.tick + r.ticks;
                run.3 += r.ticks;
            }
            _ => runs.push((r.agent_id, r.tick + r.ticks, deadline_s, r.ticks)),
        }
    }
    runs.into_iter().map(|(a, _, d, n)| (a, d, n)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn miss(agent_id: u32, tick: u64, ticks: u64) -> (MissRecord, Cause) {
        let r = MissRecord {
            agent_id,
            tick,
            ticks,
            answer: physics::misses::Answer::Late,
            release_ns: 0,
            published_ns: 1,
            deadline_ns: 500_000,
            answered_tick: tick,
            woke_ns: 0,
            process_woke_ns: 0,
            sent_ns: 0,
            received_ns: 0,
            busy_until_ns: 0,
            ipc_error: false,
        };
        (r, Cause::ReadLate)
    }

    #[test]
    fn adjacent_misses_of_an_agent_make_one_run_and_other_agents_or_gaps_another() {
        let runs = miss_runs(&[
            miss(3, 10, 1),
            miss(4, 11, 1),
            miss(3, 11, 2),
            miss(3, 20, 1),
        ]);
        assert_eq!(runs, vec![(3, 0.0005, 3), (3, 0.0005, 1), (4, 0.0005, 1)]);
    }

    #[test]
    fn staleness_is_the_latency_and_a_period_or_whole_periods_when_time_triggered() {
        let dt = 0.001;
        assert!((staleness(0.0002, dt, Actuation::AtSample) - 0.0012).abs() < 1e-12);
        // Under a period late: acts from the next release, for one period.
        assert!((staleness(0.0002, dt, Actuation::NextTick) - 0.002).abs() < 1e-12);
        // 2.5 periods late: acts from the third release after its tick.
        assert!((staleness(0.0025, dt, Actuation::NextTick) - 0.004).abs() < 1e-12);
        assert!((staleness(0.0, dt, Actuation::NextTick) - 0.002).abs() < 1e-12);
    }
}
