//! The run's latency outputs: `latency.json` (percentiles and deadline misses per agent and
//! overall), one HdrHistogram percentile-distribution file (`.hgrm`) per histogram, which the
//! standard HdrHistogram plotters read, and `latency.png` with the percentile curves.

pub use crate::contract::latency::{
    AgentLatency, FloorReport, LatencyReport, LatencyStats, FLOOR_KIND, LATENCY_SCHEMA_VERSION,
    PERCENTILES,
};

use crate::analysis::misses::MissSplit;
use crate::analysis::plots::{draw_png, ensure_font, PlotError, FONT};
use crate::contract::floor::CoreFloor;
use hdrhistogram::{Counter, Histogram};
use physics::latency::{empty_histogram, AgentHistogram};
use physics::{Pacing, PhysicsResult};
use plotters::prelude::*;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;
use swarm_runtime::files::{read_json, write_json, FileError};

/// The run's histograms: per agent (at 2 significant digits) and overall (the swarm's, recorded
/// by physics at full resolution, then the tick kinds, then the platform's floor over every
/// probed core); and the floor of each core.
pub struct LatencySet {
    /// `(kind, agent id, histogram)` for the per-agent kinds.
    pub per_agent: Vec<(String, u32, AgentHistogram)>,
    /// `(kind, histogram)`: the swarm's agent kinds, then the tick kinds, then [`FLOOR_KIND`].
    pub overall: Vec<(String, Histogram<u64>)>,
    /// What the probe on each core the run used measured (the floor probe of the processes layer).
    pub floor: Vec<CoreFloor>,
    /// The run's misses explained ([`crate::analysis::misses`]).
    pub misses: Option<MissSplit>,
}

impl LatencySet {
    pub fn from_result(result: &PhysicsResult) -> Self {
        let mut per_agent = Vec::new();
        let mut overall = Vec::new();
        for d in &result.histograms {
            match d.agent {
                Some(id) => per_agent.push((d.kind.clone(), id, d.agent_histogram())),
                None => overall.push((d.kind.clone(), d.histogram())),
            }
        }
        LatencySet {
            per_agent,
            overall,
            floor: Vec::new(),
            misses: None,
        }
    }

    /// Adds the platform floor the probes measured: each core's, and all merged as
    /// [`FLOOR_KIND`].
    pub fn with_floor(mut self, floor: Vec<CoreFloor>) -> Self {
        if !floor.is_empty() {
            let mut all = empty_histogram();
            for f in &floor {
                let _ = all.add(&f.lateness);
            }
            self.overall.push((FLOOR_KIND.to_string(), all));
        }
        self.floor = floor;
        self
    }

    /// Adds the run's misses, explained.
    pub fn with_misses(mut self, misses: MissSplit) -> Self {
        self.misses = Some(misses);
        self
    }

    /// With agents on other hosts: the control loop of each transport, merged from its agents'
    /// histograms (`control_loop-iceoryx2`, `control_loop-zenoh`), beside the swarm's.
    pub fn with_transports(mut self, remote: &[u32]) -> Self {
        if remote.is_empty() {
            return self;
        }
        for transport in ["iceoryx2", "zenoh"] {
            let mut merged = empty_histogram();
            for (kind, id, h) in &self.per_agent {
                if kind == "control_loop"
                    && crate::contract::margin::transport(remote, *id) == transport
                {
                    // Each recorded value's bucket, at the agent histogram's own precision.
                    for v in h.iter_recorded() {
                        let _ = merged.record_n(v.value_iterated_to(), v.count_at_value() as u64);
                    }
                }
            }
            self.overall
                .push((format!("control_loop-{transport}"), merged));
        }
        self
    }

    pub fn overall(&self, kind: &str) -> Option<&Histogram<u64>> {
        self.overall.iter().find(|(k, _)| k == kind).map(|(_, h)| h)
    }
}

impl LatencyStats {
    /// count, percentiles, max and mean of `h`, in nanoseconds (0 for an empty histogram).
    pub fn of<T: Counter>(h: &Histogram<T>) -> LatencyStats {
        let at = |p: f64| {
            if h.is_empty() {
                0
            } else {
                h.value_at_percentile(p)
            }
        };
        LatencyStats {
            count: h.len(),
            p50_ns: at(PERCENTILES[0].1),
            p90_ns: at(PERCENTILES[1].1),
            p99_ns: at(PERCENTILES[2].1),
            p99_9_ns: at(PERCENTILES[3].1),
            p99_99_ns: at(PERCENTILES[4].1),
            max_ns: h.max(),
            mean_ns: if h.is_empty() { 0.0 } else { h.mean() },
        }
    }
}

impl LatencyReport {
    /// The report of a run's result and its histograms.
    pub fn new(result: &PhysicsResult, set: &LatencySet) -> LatencyReport {
        let overall = set
            .overall
            .iter()
            .map(|(k, h)| (k.clone(), LatencyStats::of(h)))
            .collect();
        let mut by_agent: BTreeMap<u32, BTreeMap<String, LatencyStats>> = BTreeMap::new();
        for (kind, id, h) in &set.per_agent {
            by_agent
                .entry(*id)
                .or_default()
                .insert(kind.clone(), LatencyStats::of(h));
        }
        let agents = result
            .agents
            .iter()
            .map(|c| {
                let histograms = by_agent.remove(&c.id).unwrap_or_default();
                let entry = AgentLatency {
                    histograms,
                    deadline_misses: c.deadline_misses,
                    late_discarded: c.late_discarded,
                    rejected: c.rejected,
                    rejections: c.rejections,
                    safe_stop_ticks: c.safe_stop_ticks,
                };
                (c.id.to_string(), entry)
            })
            .collect();
        let definitions = [
            (
                "control_loop",
                "physics publishes the measurement -> physics receives the command",
            ),
            (
                "agent_wake",
                "physics publishes the measurement -> the agent's controller starts on it",
            ),
            (
                "agent_compute",
                "the agent's controller starts -> the agent publishes the command",
            ),
            (
                "tick_latency",
                "scheduled release -> every expected command received (or the deadline)",
            ),
            ("release_jitter", "actual tick start - scheduled release"),
            (
                FLOOR_KIND,
                "a thread on each core the run uses, four times a tick period, at SCHED_FIFO above the run's priority, doing nothing but sleep to absolute deadlines: wake-up - deadline",
            ),
        ]
        .into_iter()
        .map(|(k, v)| (k.to_string(), v.to_string()))
        .collect();
        LatencyReport {
            schema_version: LATENCY_SCHEMA_VERSION,
            unit: "ns".into(),
            clock: "CLOCK_MONOTONIC".into(),
            pacing: result.pacing,
            period_ns: result.period_ns,
            ticks: result.counts.ticks,
            overruns: result.counts.overruns,
            deadline_misses: result.agents.iter().map(|a| a.deadline_misses).sum(),
            definitions,
            overall,
            agents,
            floor: floor_report(result, set),
            misses: set.misses.clone(),
        }
    }

    pub fn write(&self, path: &Path) -> Result<(), FileError> {
        write_json(path, "latency report", self)
    }

    pub fn read(path: &Path) -> Result<LatencyReport, FileError> {
        read_json(path, "latency report")
    }
}

/// The floor's figures of a run, with the share of wake-ups later than its deadline.
pub fn floor_report(result: &PhysicsResult, set: &LatencySet) -> Option<FloorReport> {
    if set.floor.is_empty() {
        return None;
    }
    let deadline_ns = match result.pacing {
        Some(Pacing::Realtime { deadline_ns, .. }) => Some(deadline_ns),
        _ => None,
    };
    let (mut late, mut all) = (0u64, 0u64);
    for f in &set.floor {
        all += f.lateness.len();
        if let Some(d) = deadline_ns {
            late += f.lateness.count_between(d.saturating_add(1), u64::MAX);
        }
    }
    let period = result.period_ns.max(1);
    let mut late_periods: Vec<u64> = set
        .floor
        .iter()
        .flat_map(|f| f.stalls.iter())
        .filter(|s| deadline_ns.is_some_and(|d| s.end_ns - s.start_ns > d))
        .map(|s| s.end_ns / period)
        .collect();
    late_periods.sort_unstable();
    late_periods.dedup();
    let periods = set
        .floor
        .iter()
        .map(|f| f.lateness.len() / crate::contract::floor::SAMPLES_PER_PERIOD)
        .max()
        .unwrap_or(0);
    // Only stalls of at least STALL_MIN_NS are kept; below, every late wake-up is a period.
    let counted_late_periods =
        if deadline_ns.is_some_and(|d| d < crate::contract::floor::STALL_MIN_NS) {
            late.min(periods)
        } else {
            late_periods.len() as u64
        };
    Some(FloorReport {
        period_ns: result.period_ns,
        deadline_ns,
        late_wakeups: late,
        late_fraction: if all == 0 {
            0.0
        } else {
            late as f64 / all as f64
        },
        late_periods: counted_late_periods,
        late_period_fraction: counted_late_periods as f64 / periods.max(1) as f64,
        cores: set
            .floor
            .iter()
            .map(|f| (f.core.to_string(), LatencyStats::of(&f.lateness)))
            .collect(),
        settings: set.floor.iter().map(|f| f.settings.clone()).collect(),
    })
}

/// Writes `h` in HdrHistogram's percentile-distribution format, values in microseconds.
pub fn write_hgrm<T: Counter>(h: &Histogram<T>, path: &Path) -> Result<(), HgrmError> {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "{:>12} {:>14} {:>10} {:>14}\n",
        "Value", "Percentile", "TotalCount", "1/(1-Percentile)"
    );
    let us = |v: u64| v as f64 / 1000.0;
    let mut total = 0u64;
    if !h.is_empty() {
        for v in h.iter_quantiles(5) {
            total += v.count_since_last_iteration();
            let q = v.quantile_iterated_to();
            if q < 1.0 {
                let _ = writeln!(
                    out,
                    "{:12.3} {:2.12} {:10} {:14.2}",
                    us(v.value_iterated_to()),
                    q,
                    total,
                    1.0 / (1.0 - q)
                );
            } else {
                let _ = writeln!(
                    out,
                    "{:12.3} {:2.12} {:10}",
                    us(v.value_iterated_to()),
                    q,
                    total
                );
            }
        }
    }
    let (mean, sd) = if h.is_empty() {
        (0.0, 0.0)
    } else {
        (h.mean() / 1000.0, h.stdev() / 1000.0)
    };
    let _ = writeln!(out, "#[Mean    = {mean:12.3}, StdDeviation   = {sd:12.3}]");
    let _ = writeln!(
        out,
        "#[Max     = {:12.3}, Total count    = {:12}]",
        us(h.max()),
        h.len()
    );
    let _ = writeln!(
        out,
        "#[Buckets = {:12}, SubBuckets     = {:12}]",
        h.buckets(),
        h.distinct_values()
    );
    std::fs::write(path, out).map_err(|source| HgrmError {
        action: "write",
        path: path.to_path_buf(),
        source,
    })
}

/// A `.hgrm` file or its folder could not be written.
#[derive(Debug, thiserror::Error)]
#[error("cannot {action} {}", path.display())]
pub struct HgrmError {
    action: &'static str,
    path: std::path::PathBuf,
    #[source]
    source: std::io::Error,
}

/// Failure -> first accepted command of every restart that rejoined (ns).
pub fn rejoin_histogram(restarts: &[crate::contract::restart::Restart]) -> Histogram<u64> {
    let mut h = empty_histogram();
    for r in restarts {
        if let Some(ns) = r.first_accepted_ns {
            h.saturating_record(ns.saturating_sub(r.failed_ns).max(1));
        }
    }
    h
}

/// Writes every `.hgrm` file into `dir` (and a large swarm's [`AGENTS_LOG`], its entries over
/// `run`, the loop's length); returns their names.
pub fn write_all_hgrm(
    set: &LatencySet,
    run: std::time::Duration,
    dir: &Path,
) -> Result<Vec<String>, HgrmError> {
    std::fs::create_dir_all(dir).map_err(|source| HgrmError {
        action: "create",
        path: dir.to_path_buf(),
        source,
    })?;
    let mut names = Vec::new();
    for (kind, h) in &set.overall {
        let name = format!("{kind}.hgrm");
        write_hgrm(h, &dir.join(&name))?;
        names.push(name);
    }
    for f in &set.floor {
        let name = format!("{FLOOR_KIND}-core{}.hgrm", f.core);
        write_hgrm(&f.lateness, &dir.join(&name))?;
        names.push(name);
    }
    let agents = set
        .per_agent
        .iter()
        .map(|(_, id, _)| id)
        .collect::<std::collections::BTreeSet<_>>()
        .len();
    if agents <= AGENT_HGRM_MAX {
        for (kind, id, h) in &set.per_agent {
            let name = format!("{kind}-agent{id}.hgrm");
            write_hgrm(h, &dir.join(&name))?;
            names.push(name);
        }
    } else {
        write_agents_log(&set.per_agent, run, &dir.join(AGENTS_LOG))?;
        names.push(AGENTS_LOG.to_string());
    }
    Ok(names)
}

/// Swarms of up to this many agents get a `.hgrm` file per agent and histogram; a larger
/// swarm's per-agent histograms all go into [`AGENTS_LOG`] (else 30 000 files at 10 000 agents,
/// whose writing and removal took seconds).
pub const AGENT_HGRM_MAX: usize = 64;

/// The per-agent histograms of a large swarm: an HdrHistogram V2 log, one entry per agent and
/// histogram, tagged `<histogram>-agent<id>` (the `.hgrm` file's name without its extension),
/// values in ns.
pub const AGENTS_LOG: &str = "agents.hlog";

fn write_agents_log(
    per_agent: &[(String, u32, AgentHistogram)],
    run: std::time::Duration,
    path: &Path,
) -> Result<(), HgrmError> {
    use hdrhistogram::serialization::interval_log::{IntervalLogWriterBuilder, Tag};
    use hdrhistogram::serialization::V2DeflateSerializer;
    let failed = |source| HgrmError {
        action: "write",
        path: path.to_path_buf(),
        source,
    };
    let mut text = Vec::new();
    let mut serializer = V2DeflateSerializer::new();
    let mut builder = IntervalLogWriterBuilder::new();
    builder
        .add_comment(" swarm runtime: every agent's histograms over the whole run, values in ns");
    let mut log = builder
        .begin_log_with(&mut text, &mut serializer)
        .map_err(failed)?;
    for (kind, id, h) in per_agent {
        let tag = format!("{kind}-agent{id}");
        log.write_histogram(h, std::time::Duration::ZERO, run, Tag::new(&tag))
            .map_err(|e| failed(std::io::Error::other(format!("{tag}: {e:?}"))))?;
    }
    drop(log);
    std::fs::write(path, text).map_err(failed)
}

/// `latency.png`: the overall percentile curves, x as 1/(1-p) on a log scale.
pub fn plot_latency(
    set: &LatencySet,
    title: &str,
    deadline_ns: Option<u64>,
    path: &Path,
) -> Result<(), PlotError> {
    ensure_font()?;
    let curves: Vec<(String, Vec<(f64, f64)>)> = set
        .overall
        .iter()
        .filter(|(_, h)| !h.is_empty())
        .map(|(k, h)| {
            let pts = h
                .iter_quantiles(5)
                .filter(|v| v.quantile_iterated_to() < 1.0)
                .map(|v| {
                    let x = (1.0 / (1.0 - v.quantile_iterated_to())).log10();
                    (x, v.value_iterated_to() as f64 / 1000.0)
                })
                .collect();
            (k.clone(), pts)
        })
        .collect();
    let x_max = curves
        .iter()
        .flat_map(|(_, p)| p.iter().map(|v| v.0))
        .fold(2.0_f64, f64::max)
        .min(6.0);
    let y_max = curves
        .iter()
        .flat_map(|(_, p)| p.iter().map(|v| v.1))
        .chain(deadline_ns.map(|d| d as f64 / 1000.0))
        .fold(1.0_f64, f64::max)
        * 1.1;
    draw_png(path, (1200, 750), |root| {
        root.fill(&WHITE)?;
        let mut chart = ChartBuilder::on(root)
            .caption(title, (FONT, 22))
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(80)
            .build_cartesian_2d(0.0..x_max, (0.1f64..y_max).log_scale())?;
        chart
            .configure_mesh()
            .x_desc("percentile")
            .y_desc("latency (us)")
            .x_labels(7)
            .x_label_formatter(&|x| {
                let p = format!("{:.4}", 100.0 * (1.0 - 10f64.powf(-*x)));
                format!("{}%", p.trim_end_matches('0').trim_end_matches('.'))
            })
            .label_style((FONT, 15))
            .draw()?;
        let colours = [
            BLUE,
            RED,
            RGBColor(0, 150, 0),
            MAGENTA,
            RGBColor(230, 140, 0),
        ];
        for (k, (name, pts)) in curves.iter().enumerate() {
            let c = colours[k % colours.len()];
            chart
                .draw_series(LineSeries::new(
                    pts.iter().map(|&(x, y)| (x, y.max(0.1))),
                    c.stroke_width(2),
                ))?
                .label(name.as_str())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2))
                });
        }
        if let Some(d) = deadline_ns {
            let y = d as f64 / 1000.0;
            chart
                .draw_series(LineSeries::new([(0.0, y), (x_max, y)], BLACK.mix(0.6)))?
                .label("deadline")
                .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.mix(0.6)));
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font((FONT, 15))
            .position(SeriesLabelPosition::UpperLeft)
            .draw()?;
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use hdrhistogram::serialization::interval_log::{IntervalLogIterator, LogEntry};
    use hdrhistogram::serialization::Deserializer;

    fn set_of(agents: u32) -> LatencySet {
        let per_agent = (1..=agents)
            .flat_map(|id| {
                ["agent_wake", "agent_compute"].map(|kind| {
                    let mut h = physics::latency::agent_histogram();
                    h.saturating_record_n(1_000 * u64::from(id), id);
                    (kind.to_string(), id, h)
                })
            })
            .collect();
        LatencySet {
            per_agent,
            overall: vec![("tick_latency".into(), empty_histogram())],
            floor: Vec::new(),
            misses: None,
        }
    }

    #[test]
    fn a_small_swarm_gets_a_file_per_agent_and_a_large_one_a_tagged_log() {
        let dir = std::env::temp_dir().join(format!("hgrm-{}", std::process::id()));
        let run = std::time::Duration::from_secs(3);
        let small = write_all_hgrm(&set_of(2), run, &dir.join("small")).unwrap();
        assert_eq!(small.len(), 1 + 2 * 2);
        assert!(small.contains(&"agent_compute-agent2.hgrm".to_string()));

        let agents = AGENT_HGRM_MAX as u32 + 1;
        let large = write_all_hgrm(&set_of(agents), run, &dir.join("large")).unwrap();
        assert_eq!(large, ["tick_latency.hgrm", AGENTS_LOG]);
        let text = std::fs::read(dir.join("large").join(AGENTS_LOG)).unwrap();
        let mut seen = 0;
        let mut deserializer = Deserializer::new();
        for entry in IntervalLogIterator::new(&text) {
            let LogEntry::Interval(h) = entry.unwrap() else {
                continue;
            };
            let tag = h.tag().unwrap().as_str().to_string();
            let id: u32 = tag.rsplit_once("-agent").unwrap().1.parse().unwrap();
            assert_eq!(h.duration(), run, "{tag}");
            let decoded: Histogram<u64> = deserializer
                .deserialize(&mut decoded_bytes(h.encoded_histogram()).as_slice())
                .unwrap();
            assert_eq!(decoded.len(), u64::from(id), "{tag}");
            assert_eq!(
                decoded.highest_equivalent(decoded.max()),
                decoded.highest_equivalent(1_000 * u64::from(id)),
                "{tag}"
            );
            seen += 1;
        }
        assert_eq!(seen, 2 * agents);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    fn decoded_bytes(text: &str) -> Vec<u8> {
        use base64::Engine;
        base64::engine::general_purpose::STANDARD
            .decode(text)
            .unwrap()
    }
}
