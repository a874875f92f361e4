//! `orchestrator bench`: the same swarm run over processes in real time, once per variant:
//! a null controller (the same IPC, no computation) beside the full controller with each QP
//! solver, so the runtime's own cost is visible next to the controller's.

pub use crate::contract::bench::{
    BenchReport, BenchRow, Machine, RemoteRow, Variant, BENCH_SCHEMA_VERSION,
};

use crate::analysis::latency::{floor_report, FLOOR_KIND};
use crate::processes::remote::{LinkKeysSource, RemoteRun};
use crate::runner::{run_swarm, RunOptions, RunOutcome};
use bridge::proxy::LinkShape;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use swarm_model::Scenario;
use swarm_runtime::files::{read_json, write_json, FileError};

impl BenchReport {
    pub fn write(&self, path: &Path) -> Result<(), FileError> {
        write_json(path, "bench report", self)
    }

    pub fn read(path: &Path) -> Result<BenchReport, FileError> {
        read_json(path, "bench report")
    }
}

impl Machine {
    pub fn read() -> Machine {
        let cpuinfo = std::fs::read_to_string("/proc/cpuinfo").unwrap_or_default();
        let cpu = cpuinfo
            .lines()
            .find_map(|l| {
                l.strip_prefix("model name")
                    .map(|r| r.trim_start_matches([' ', '\t', ':']).to_string())
            })
            .unwrap_or_else(|| "unknown".into());
        let read = |p: &str| {
            std::fs::read_to_string(p)
                .map(|s| s.trim().to_string())
                .unwrap_or_else(|_| "unknown".into())
        };
        Machine {
            cpu,
            cores: core_affinity::get_core_ids().map_or(0, |c| c.len()),
            kernel: read("/proc/sys/kernel/osrelease"),
            sched_rt_runtime_us: read("/proc/sys/kernel/sched_rt_runtime_us"),
        }
    }
}

/// Why a benchmark could not run.
#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    #[error("the scenario is not valid TOML")]
    Toml(#[from] toml::de::Error),
    #[error("[{0}] is not a table")]
    NotATable(String),
    #[error("cannot write the scenario back as TOML")]
    Write(#[from] toml::ser::Error),
    #[error(transparent)]
    Scenario(#[from] swarm_model::ScenarioError),
    #[error(transparent)]
    Run(#[from] crate::runner::RunError),
}

/// The scenario text with `[section] key = value` set (other comments and layout are lost;
/// the values are not).
pub fn set_fields(base: &str, fields: &[(&str, &str, toml::Value)]) -> Result<String, BenchError> {
    let mut table: toml::Table = base.parse()?;
    for (section, key, value) in fields {
        let entry = table
            .entry(section.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        let toml::Value::Table(t) = entry else {
            return Err(BenchError::NotATable(section.to_string()));
        };
        t.insert(key.to_string(), value.clone());
    }
    Ok(toml::to_string(&table)?)
}

/// The scenario text with the rate, the duration and the solver set.
pub fn variant_text(
    base: &str,
    rate_hz: f64,
    duration_s: f64,
    solver: &str,
) -> Result<String, BenchError> {
    set_fields(
        base,
        &[
            ("simulation", "dt", toml::Value::Float(1.0 / rate_hz)),
            ("simulation", "duration", toml::Value::Float(duration_s)),
            (
                "controller",
                "qp_solver",
                toml::Value::String(solver.into()),
            ),
        ],
    )
}

fn children_cpu_s() -> f64 {
    swarm_runtime::usage::ResourceUsage::of_children().cpu_s
}

fn us(h: Option<&hdrhistogram::Histogram<u64>>, p: f64) -> f64 {
    h.filter(|h| !h.is_empty())
        .map_or(0.0, |h| h.value_at_percentile(p) as f64 / 1000.0)
}

fn row(variant: Variant, o: &RunOutcome, cpu_s: f64) -> BenchRow {
    let l = &o.latency;
    let tick = l.overall("tick_latency");
    let r = &o.result;
    let mut failures: Vec<String> = r
        .realtime
        .failures()
        .map(|f| format!("physics {}: {}", f.setting, f.detail))
        .collect();
    failures.dedup();
    let split = l.misses.clone().unwrap_or_default();
    let margin = o.report.runtime.as_ref().and_then(|rt| rt.margin.as_ref());
    let usage = o
        .report
        .runtime
        .as_ref()
        .and_then(|rt| rt.physics_usage)
        .unwrap_or_default();
    BenchRow {
        variant,
        agents: r.agents.len(),
        agent_processes: o
            .report
            .runtime
            .as_ref()
            .map_or(0, |rt| rt.processes.agent_processes),
        ticks: r.counts.ticks,
        deadline_misses: o.deadline_misses(),
        runtime_misses: split.runtime,
        platform_misses: split.platform,
        controller_misses: split.controller,
        ticks_missed_pct: 100.0 * r.counts.ticks_with_misses as f64 / r.counts.ticks.max(1) as f64,
        overruns: r.counts.overruns,
        tick_p50_us: us(tick, 50.0),
        tick_p99_us: us(tick, 99.0),
        tick_p999_us: us(tick, 99.9),
        tick_max_us: tick.map_or(0.0, |h| h.max() as f64 / 1000.0),
        loop_p50_us: us(l.overall("control_loop"), 50.0),
        loop_p99_us: us(l.overall("control_loop"), 99.0),
        compute_p99_us: us(l.overall("agent_compute"), 99.0),
        jitter_p99_us: us(l.overall("release_jitter"), 99.0),
        // No loop (physics died before its result): no share to give.
        cpu_pct_of_one_core: if r.loop_wall_time_s > 0.0 {
            100.0 * cpu_s / r.loop_wall_time_s
        } else {
            0.0
        },
        physics_cpu_pct_of_one_core: usage.loop_cpu_pct_of_one_core,
        startup_s: usage.startup_s,
        physics_peak_rss_mib: usage.peak_rss_mib,
        coasted_ticks: r.counts.stalled_ticks,
        frames_not_recorded: r.counts.frames_dropped,
        floor_p50_us: us(l.overall(FLOOR_KIND), 50.0),
        floor_p99_us: us(l.overall(FLOOR_KIND), 99.0),
        floor_max_us: l
            .overall(FLOOR_KIND)
            .map_or(0.0, |h| h.max() as f64 / 1000.0),
        floor_late_pct: floor_report(r, l).map_or(0.0, |f| 100.0 * f.late_period_fraction),
        realtime_failures: failures,
        margin_need_m: margin.map_or([0.0; 3], |m| m.worst()),
        delta_safe_m: margin.map_or(0.0, |m| m.delta_safe),
        remote: None,
    }
}

/// Runs every variant of `base` (scenario TOML) in turn, each into `out/<variant>`.
/// What one `bench` runs: the swarm, its rate and length, the variants and the remote counts.
pub struct BenchPlan<'a> {
    /// Scenario TOML.
    pub base: &'a str,
    pub rate_hz: f64,
    pub duration_s: f64,
    pub variants: &'a [Variant],
    pub opts: &'a RunOptions,
    pub remote: Option<&'a RemoteBench>,
}

pub fn run_bench(
    plan: &BenchPlan,
    out: &Path,
    mut progress: impl FnMut(&BenchRow),
) -> Result<Vec<BenchRow>, BenchError> {
    let BenchPlan {
        base,
        rate_hz,
        duration_s,
        variants,
        opts,
        remote,
    } = *plan;
    let mut rows = Vec::new();
    let counts = remote.map_or(vec![0], |r| r.counts.clone());
    for &v in variants {
        let solver = if v == Variant::Clarabel {
            "clarabel"
        } else {
            "projection"
        };
        let text = variant_text(base, rate_hz, duration_s, solver)?;
        let scenario = Scenario::from_toml(&text, "bench variant")?;
        for &count in &counts {
            let mut o = opts.clone();
            o.null_controller = v == Variant::Null;
            o.plots = false;
            if let Some(r) = remote {
                o.remote = r.run(&scenario.ids(), count);
            }
            let dir: PathBuf = match remote {
                Some(_) => out.join(format!("{}-remote-{count}", v.name())),
                None => out.join(v.name()),
            };
            let cpu0 = children_cpu_s();
            let outcome = run_swarm(&text, &scenario, &dir, &o)?;
            let mut r = row(v, &outcome, children_cpu_s() - cpu0);
            if remote.is_some() {
                r.remote = Some(RemoteRow::of(&outcome, count));
            }
            progress(&r);
            rows.push(r);
            if outcome.supervision.interrupted {
                return Ok(rows);
            }
        }
    }
    Ok(rows)
}

/// The table printed and written to `bench.md`.
pub fn table(
    machine: &Machine,
    rows: &[BenchRow],
    rate_hz: f64,
    duration_s: f64,
    deadline_us: f64,
) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "machine: {} ({} cores), Linux {}, sched_rt_runtime_us {}; {rate_hz} Hz for {duration_s} s, deadline {deadline_us} us",
        machine.cpu, machine.cores, machine.kernel, machine.sched_rt_runtime_us
    );
    let _ = writeln!(s, "\n| variant | agents | procs | ticks | misses | runtime | platform | controller | ticks missed % | overruns | tick p50 | tick p99 | tick p99.9 | tick max | loop p50 | loop p99 | compute p99 | jitter p99 | CPU % of 1 core | floor p50 | floor p99 | floor max | floor late periods % |");
    let _ = writeln!(
        s,
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"
    );
    for r in rows {
        let label = match &r.remote {
            Some(m) => format!("{}, {} remote", r.variant.name(), m.remote_agents),
            None => r.variant.name().to_string(),
        };
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {} | {} | {} | {:.3} | {} | {:.0} | {:.0} | {:.0} | {:.0} | {:.0} | {:.0} | {:.1} | {:.0} | {:.0} | {:.0} | {:.0} | {:.0} | {:.3} |",
            label, r.agents, r.agent_processes, r.ticks, r.deadline_misses,
            r.runtime_misses, r.platform_misses, r.controller_misses, r.ticks_missed_pct, r.overruns,
            r.tick_p50_us, r.tick_p99_us, r.tick_p999_us, r.tick_max_us, r.loop_p50_us, r.loop_p99_us,
            r.compute_p99_us, r.jitter_p99_us, r.cpu_pct_of_one_core,
            r.floor_p50_us, r.floor_p99_us, r.floor_max_us, r.floor_late_pct
        );
    }
    let _ = writeln!(s, "\nlatencies in us; tick = scheduled release -> all commands in; loop = measurement published -> command received; floor = the platform's own wake-up lateness, probed on the run's cores during the same run (late: past the deadline)");
    let remote = remote_table(rows);
    s.push_str(&remote);
    if !remote.is_empty() {
        let _ = writeln!(s, "\nremote: the last agents in scenario order, each served by an `orchestrator agents` process on this machine over Zenoh; local loop = the iceoryx2 agents' control loop; margin = the sensing margin the worst follower's measured staleness needs (docs/METHOD.md)");
    }
    for f in rows.iter().flat_map(|r| r.realtime_failures.iter()).take(3) {
        let _ = writeln!(s, "real-time setting not applied: {f}");
    }
    s
}

/// How `bench` runs remote agents: the same swarm with each count of them remote (the last
/// agents in scenario order), launched here, over the link as shaped.
#[derive(Clone, Debug, PartialEq)]
pub struct RemoteBench {
    pub counts: Vec<usize>,
    pub link: String,
    pub shape: Option<LinkShape>,
    pub keys: LinkKeysSource,
}

impl RemoteBench {
    /// The remote part of a run with the last `count` of `ids` remote (none for 0).
    pub fn run(&self, ids: &[u32], count: usize) -> Option<RemoteRun> {
        (count > 0).then(|| RemoteRun {
            agents: ids[ids.len().saturating_sub(count)..].to_vec(),
            link: self.link.clone(),
            launch_here: true,
            shape: self.shape,
            keys: self.keys.clone(),
        })
    }
}

impl RemoteRow {
    pub fn of(o: &crate::runner::RunOutcome, remote_agents: usize) -> RemoteRow {
        let l = &o.latency;
        let at = |kind: &str, q: f64| {
            l.overall(kind)
                .filter(|h| !h.is_empty())
                .map_or(0.0, |h| h.value_at_quantile(q) as f64 / 1e3)
        };
        let local = if remote_agents > 0 {
            "control_loop-iceoryx2"
        } else {
            "control_loop"
        };
        let rt = o.report.runtime.as_ref();
        let remote = rt.and_then(|rt| rt.remote.as_ref());
        RemoteRow {
            remote_agents,
            link: remote
                .and_then(|r| r.relay.as_ref())
                .map_or("loopback".to_string(), |r| r.shape.clone()),
            local_loop_p50_us: at(local, 0.5),
            local_loop_p99_us: at(local, 0.99),
            zenoh_loop_p50_us: at("control_loop-zenoh", 0.5),
            zenoh_loop_p99_us: at("control_loop-zenoh", 0.99),
            zenoh_loop_p9999_us: at("control_loop-zenoh", 0.9999),
            zenoh_loop_max_us: at("control_loop-zenoh", 1.0),
            link_misses: rt.map_or(0, |rt| rt.misses.link),
            link_kbytes_per_s: remote.map_or(0.0, |r| r.link_bytes_per_s / 1e3),
        }
    }
}

/// The bench table of the rows with remote figures (empty when none has them).
pub fn remote_table(rows: &[crate::runner::bench::BenchRow]) -> String {
    use std::fmt::Write as _;
    let mut s = String::new();
    for row in rows {
        let Some(r) = &row.remote else { continue };
        if s.is_empty() {
            s.push_str("\n| variant | remote | link | local loop p50 | local loop p99 | zenoh loop p50 | p99 | p99.99 | max | link misses | link kB/s | margin needed p99 / p99.99 / max (mm) | delta_safe (mm) |\n|---|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---|---:|\n");
        }
        let [a, b, c] = row.margin_need_m.map(|m| m * 1e3);
        let _ = writeln!(
            s,
            "| {} | {} | {} | {:.0} | {:.0} | {:.0} | {:.0} | {:.0} | {:.0} | {} | {:.1} | {a:.2} / {b:.2} / {c:.2} | {:.0} |",
            row.variant.name(), r.remote_agents, r.link, r.local_loop_p50_us, r.local_loop_p99_us,
            r.zenoh_loop_p50_us, r.zenoh_loop_p99_us, r.zenoh_loop_p9999_us, r.zenoh_loop_max_us,
            r.link_misses, r.link_kbytes_per_s, row.delta_safe_m * 1e3
        );
    }
    s
}
