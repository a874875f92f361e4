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

pub use crate::contract::margin::{transport, AgentMargin, CollisionMargin, MarginReport};

use crate::analysis::latency::LatencySet;
use crate::analysis::misses::Cause;
use hdrhistogram::Histogram;
use physics::latency::AgentHistogram;
use physics::misses::MissRecord;
use swarm_model::scenario::Actuation;
use swarm_model::Scenario;
use swarm_world::recorder::SafetySummary;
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

/// One agent's command staleness over the run: its accepted commands' control-loop latency and
/// the staleness of the command in force (misses included) at each quantile, its missed ticks
/// and the longest run of them.
#[derive(Clone, Copy)]
struct Staleness {
    latency_s: [f64; 3],
    staleness_s: [f64; 3],
    missed_ticks: u64,
    longest_miss_run: u64,
}

/// One agent's staleness from its control-loop histogram (`accepted`) and its runs of misses
/// (`runs`: this agent's only).
fn staleness_of(
    accepted: Option<&AgentHistogram>,
    runs: &[(u32, f64, u64)],
    period_s: f64,
    actuation: Actuation,
) -> Staleness {
    let accepted = accepted.filter(|h| !h.is_empty());
    let latency_s =
        QUANTILES.map(|(_, q)| accepted.map_or(0.0, |h| h.value_at_quantile(q) as f64 * 1e-9));
    let mut stale = Histogram::<u64>::new(3).expect("3 significant digits");
    let ns = |s: f64| (s * 1e9).round().max(1.0) as u64;
    for v in accepted.iter().flat_map(|h| h.iter_recorded()) {
        let l = v.value_iterated_to() as f64 * 1e-9;
        let _ = stale.record_n(
            ns(staleness(l, period_s, actuation)),
            v.count_at_value() as u64,
        );
    }
    let (mut missed_ticks, mut longest_miss_run) = (0, 0);
    for &(_, deadline_s, n) in runs {
        longest_miss_run = longest_miss_run.max(n);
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
    Staleness {
        latency_s,
        staleness_s,
        missed_ticks,
        longest_miss_run,
    }
}

impl MarginReport {
    /// The margin of every follower of a run, from its control-loop histograms, its misses
    /// and its summary, and with `[safety]` the collision barrier's. `remote` lists the agents
    /// served over Zenoh.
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
        // Looked up by agent once, not searched for each agent (10 000 agents have 10 000
        // histograms and as many runs of misses).
        let loops: std::collections::HashMap<u32, &AgentHistogram> = set
            .per_agent
            .iter()
            .filter(|(kind, _, _)| kind == "control_loop")
            .map(|(_, agent, h)| (*agent, h))
            .collect();
        let of = |id: u32| {
            // `runs` is sorted by agent.
            let from = runs.partition_point(|r| r.0 < id);
            let to = from + runs[from..].partition_point(|r| r.0 == id);
            staleness_of(
                loops.get(&id).copied(),
                &runs[from..to],
                period_s,
                actuation,
            )
        };
        // Every robot's once: the followers' margins read theirs, the collision barrier (every
        // robot's, leaders' too) the stalest.
        let stale: std::collections::BTreeMap<u32, Staleness> =
            scenario.agents.iter().map(|a| (a.id, of(a.id))).collect();
        let mut exceeded: [Vec<u32>; 3] = Default::default();
        let agents = summary
            .followers
            .iter()
            .map(|f| {
                let s = stale.get(&f.id).copied().unwrap_or_else(|| of(f.id));
                let need_m = s.staleness_s.map(|s| f.max_reference_speed * s);
                for (k, need) in need_m.iter().enumerate() {
                    if *need > delta_safe {
                        exceeded[k].push(f.id);
                    }
                }
                AgentMargin {
                    id: f.id,
                    transport: transport(remote, f.id).to_string(),
                    max_reference_speed: f.max_reference_speed,
                    latency_s: s.latency_s,
                    staleness_s: s.staleness_s,
                    missed_ticks: s.missed_ticks,
                    longest_miss_run: s.longest_miss_run,
                    need_m,
                }
            })
            .collect();
        let collision = scenario.safety.map(|spec| {
            let mut stalest = [0.0f64; 3];
            for s in stale.values() {
                for (w, v) in stalest.iter_mut().zip(s.staleness_s) {
                    *w = w.max(v);
                }
            }
            CollisionMargin::new(scenario, &summary.safety, spec.margin(), stalest)
        });
        MarginReport {
            delta_safe,
            lambda: scenario.sensing.lambda,
            actuation,
            period_s,
            quantiles: QUANTILES.map(|(name, _)| name.to_string()),
            agents,
            exceeded,
            collision,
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

    /// A warning line when a need exceeds `delta_safe` (naming the quantile and the agents) or
    /// the collision barrier's margin.
    pub fn warning(&self) -> Option<String> {
        let Some(k) = self.exceeded.iter().position(|e| !e.is_empty()) else {
            return self.collision.as_ref().and_then(CollisionMargin::warning);
        };
        Some(format!(
            "margin: at {} control-loop latency, reference links of agents {:?} can open by up to {:.4} m while a command is stale, more than delta_safe = {} m",
            self.quantiles[k],
            self.exceeded[k],
            self.worst()[k],
            self.delta_safe
        ))
    }

    /// Whether the worst latency seen needs more than `delta_safe`, or more than the collision
    /// barrier's margin (what `--require-margin` fails on).
    pub fn max_exceeded(&self) -> bool {
        !self.exceeded[2].is_empty() || self.collision.as_ref().is_some_and(|c| c.exceeded[2])
    }

    /// One summary line (two with `[safety]`).
    pub fn line(&self) -> String {
        let [p99, p9999, max] = self.worst();
        let mut line = format!(
            "margin needed by latency (worst follower): {p99:.2e} m at p99, {p9999:.2e} m at p99.99, {max:.2e} m at max, against delta_safe = {} m",
            self.delta_safe
        );
        if let Some(c) = &self.collision {
            let [p99, p9999, max] = c.need_m;
            line += &format!(
                "\n  collision margin needed by latency: {p99:.2e} m at p99, {p9999:.2e} m at p99.99, {max:.2e} m at max, against safety.margin = {:.2e} m",
                c.margin_m
            );
        }
        line
    }
}

impl CollisionMargin {
    fn new(
        scenario: &Scenario,
        seen: &SafetySummary,
        margin_m: f64,
        staleness_s: [f64; 3],
    ) -> CollisionMargin {
        let limits: Option<Vec<f64>> = (0..scenario.agents.len())
            .map(|i| scenario.input_limit(i).map(|l| l.largest_norm()))
            .collect();
        let max_accel = limits.map(|l| l.into_iter().fold(0.0, f64::max));
        let a = max_accel.unwrap_or(0.0);
        let need_m = staleness_s.map(|tau| {
            let pair = seen.max_closing_speed * tau + a * tau * tau;
            let obstacle = seen.max_obstacle_closing_speed * tau + 0.5 * a * tau * tau;
            pair.max(obstacle)
        });
        CollisionMargin {
            margin_m,
            max_closing_speed: seen.max_closing_speed,
            max_obstacle_closing_speed: seen.max_obstacle_closing_speed,
            max_accel,
            staleness_s,
            need_m,
            exceeded: need_m.map(|n| n > margin_m),
        }
    }

    fn warning(&self) -> Option<String> {
        let k = self.exceeded.iter().position(|&e| e)?;
        Some(format!(
            "margin: at {} staleness ({:.2e} s) robots can close by up to {:.4} m more than the collision barrier planned, more than safety.margin = {:.2e} m",
            QUANTILES[k].0, self.staleness_s[k], self.need_m[k], self.margin_m
        ))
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
    fn each_follower_is_charged_its_own_latency_and_misses_only() {
        let scenario = Scenario::from_toml(swarm_model::DEFAULT_SCENARIO, "t").unwrap();
        let summary = crate::sim::simulate(&scenario, |_| {}).unwrap().summary;
        let histogram = |ns: u64| {
            let mut h = AgentHistogram::new(2).unwrap();
            h.record(ns).unwrap();
            h
        };
        let set = LatencySet {
            per_agent: vec![
                ("control_loop".into(), 3, histogram(100_000)),
                ("agent_wake".into(), 7, histogram(900_000)),
                ("control_loop".into(), 7, histogram(300_000)),
            ],
            overall: Vec::new(),
            floor: Vec::new(),
            misses: None,
        };
        let misses = [miss(7, 10, 5), miss(3, 100, 1), miss(7, 50, 2)];
        let report = MarginReport::of_run(&scenario, &summary, &set, &misses, &[]);
        let of = |id: u32| report.agents.iter().find(|a| a.id == id).unwrap();
        assert_eq!((of(7).missed_ticks, of(7).longest_miss_run), (7, 5));
        assert_eq!((of(3).missed_ticks, of(3).longest_miss_run), (1, 1));
        assert_eq!((of(4).missed_ticks, of(4).longest_miss_run), (0, 0));
        // Its own control loop, not another kind's or another agent's.
        assert!(
            (of(7).latency_s[2] - 300e-6).abs() < 3e-6,
            "{:?}",
            of(7).latency_s
        );
        assert!(
            (of(3).latency_s[2] - 100e-6).abs() < 1e-6,
            "{:?}",
            of(3).latency_s
        );
        assert_eq!(of(4).latency_s, [0.0; 3]);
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

    #[test]
    fn the_collision_margin_is_the_closing_over_the_staleness_against_safety_margin() {
        // Case (iii) through a gap: |u| <= 2, robots of radius 0.1 m.
        let text = include_str!("../../../scenarios/gap-case-iii.toml");
        let scenario = Scenario::from_toml(text, "t").unwrap();
        let seen = SafetySummary {
            max_closing_speed: 1.0,
            max_obstacle_closing_speed: 2.0,
            ..SafetySummary::default()
        };
        // margin 5 % of 0.1 m = 5 mm.
        let c = CollisionMargin::new(&scenario, &seen, 0.005, [0.0012, 0.002, 0.05]);
        let a = c.max_accel.expect("bounds");
        assert_eq!(a, 2.0);
        for (k, tau) in [0.0012f64, 0.002, 0.05].into_iter().enumerate() {
            let pair = tau + a * tau * tau;
            let obstacle = 2.0 * tau + 0.5 * a * tau * tau;
            assert!((c.need_m[k] - pair.max(obstacle)).abs() < 1e-15, "{k}");
        }
        // 2.4 mm and 4 mm fit in 5 mm; a 50 ms stall does not.
        assert_eq!(c.exceeded, [false, false, true]);
        assert!(c.warning().unwrap().contains("at max staleness"));
    }
}
