//! `orchestrator soak`: hours of real-time running, watched and judged.

use crate::cli::SoakArgs;
use anyhow::{anyhow, bail, Result};
use orchestrator::processes::chaos::ChaosSpec;
use orchestrator::runner::bench::set_fields;
use orchestrator::runner::run_swarm_monitored;
use orchestrator::runner::soak::{
    shared_memory_files, trends, SharedMemoryFiles, SoakLimits, SoakMonitor, SoakReport,
    SOAK_SCHEMA_VERSION,
};
use orchestrator::units::{parse_duration, seconds};
use orchestrator::{errln, out, outln};
use std::path::PathBuf;
use std::process::ExitCode;
use swarm_model::Scenario;

pub fn run(args: &SoakArgs) -> Result<ExitCode> {
    let duration = parse_duration(&args.duration).map_err(|e| anyhow!(e))?;
    let status_every = seconds("--status-every-s", args.status_every_s)
        .ok()
        .filter(|d| d.as_secs_f64() >= 1.0 && *d <= duration)
        .ok_or_else(|| {
            anyhow!(
                "--status-every-s is {:?}: it must be at least 1 s and at most the soak's --duration ({} s)",
                args.status_every_s,
                duration.as_secs_f64()
            )
        })?;
    if let Some(p) = args.max_rss_growth_pct {
        if !(p.is_finite() && p >= 0.0) {
            bail!("--max-rss-growth-pct is {p}: it must be a percentage of at least 0");
        }
    }
    let (base, text) = super::load_with_text(args.scenario.as_deref(), args.process.actuation)?;
    let text = set_fields(
        &text,
        &[(
            "simulation",
            "duration",
            toml::Value::Float(duration.as_secs_f64()),
        )],
    )?;
    let scenario = Scenario::from_toml(&text, &base.name)?;
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("out").join(format!("{}-soak", scenario.name)));
    args.process.check_link_flags()?;
    let mut opts = args.process.options()?;
    opts.plots = !args.no_plots;
    opts.chaos = args
        .chaos
        .as_deref()
        .map(ChaosSpec::parse)
        .transpose()
        .map_err(|e| anyhow!(e))?;
    if let Some(ms) = args.max_rejoin_ms {
        if !(ms.is_finite() && ms > 0.0) {
            bail!("--max-rejoin-ms is {ms}: it must be a positive number of milliseconds");
        }
    }

    let machine = orchestrator::runner::bench::Machine::read();
    let shm_before = shared_memory_files();
    let mut monitor = SoakMonitor::new(&out, status_every, args.quiet);
    if !args.quiet {
        errln!(
            "soak {}: {} agents for {:.0} s, status every {} s, into {}; {} ({} cores), Linux {}",
            scenario.name,
            scenario.agents.len(),
            duration.as_secs_f64(),
            args.status_every_s,
            out.display(),
            machine.cpu,
            machine.cores,
            machine.kernel
        );
    }
    let outcome = run_swarm_monitored(&text, &scenario, &out, &opts, &mut |v| monitor.observe(v))?;
    let shm_after = shared_memory_files();
    let leftover: Vec<&String> = shm_after
        .iter()
        .filter(|f| !shm_before.contains(f))
        .collect();
    let trend = trends(&monitor.samples);
    let summary = &outcome.summary;

    let mut failures = Vec::new();
    if let Some(why) = outcome.run_failure() {
        failures.push(why);
    }
    let misses = outcome.deadline_misses();
    if let Some(max) = args.max_deadline_misses {
        if misses > max {
            failures.push(format!(
                "{misses} deadline misses > --max-deadline-misses {max}"
            ));
        }
    }
    let split = outcome
        .report
        .runtime
        .as_ref()
        .map(|rt| rt.misses.clone())
        .unwrap_or_default();
    if let Some(max) = args.max_runtime_misses {
        if split.runtime > max {
            failures.push(format!(
                "{} misses caused by the runtime > --max-runtime-misses {max} (misses.csv)",
                split.runtime
            ));
        }
    }
    if let Err(e) = super::margin_verdict(&outcome.report, args.process.require_margin) {
        failures.push(format!("{e:#}"));
    }
    if let Some(max) = args.max_rss_growth_pct {
        for t in trend.iter().filter(|t| t.rss_growth_pct > max) {
            failures.push(format!(
                "{} resident memory grew {:.1} % ({} -> {} KiB) > --max-rss-growth-pct {max}",
                t.process, t.rss_growth_pct, t.first_rss_kib, t.last_rss_kib
            ));
        }
        if trend.is_empty() {
            failures.push(
                "no memory sample was taken: the run was shorter than --status-every-s".into(),
            );
        }
    }
    if args.require_rigid && !summary.rigidity_lost_intervals.is_empty() {
        failures.push(format!(
            "rigidity lost {} time(s), first at t = {:.3} s (--require-rigid)",
            summary.rigidity_lost_intervals.len(),
            summary.rigidity_lost_intervals[0][0]
        ));
    }
    let restarts = &outcome.supervision.restarts;
    if let Some(max) = args.max_rejoin_ms {
        for r in restarts {
            if let Some(ms) = r.rejoin_ms().filter(|&ms| ms > max) {
                failures.push(format!(
                    "agent process {} rejoined {ms:.1} ms after its {:?} > --max-rejoin-ms {max}",
                    r.host, r.kind
                ));
            }
        }
    }
    for host in outcome.unrejoined() {
        failures.push(format!(
            "agent process {host} was restarted but never answered again"
        ));
    }
    for d in outcome.agent_deaths() {
        failures.push(format!(
            "agent process {} (agents {:?}) died: {}",
            d.host, d.agents, d.status
        ));
    }
    if !leftover.is_empty() {
        failures.push(format!(
            "{} iceoryx2 file(s) of the run stayed behind",
            leftover.len()
        ));
    }

    let soak = SoakReport {
        schema_version: SOAK_SCHEMA_VERSION,
        scenario: scenario.name.clone(),
        machine,
        realtime: outcome
            .report
            .runtime
            .as_ref()
            .map(|rt| rt.realtime.clone()),
        duration_s: duration.as_secs_f64(),
        status_every_s: args.status_every_s,
        ticks: outcome.result.counts.ticks,
        deadline_misses: misses,
        misses: split,
        min_log10_det_bff: summary.min_log10_det_bff,
        rigidity_lost_intervals: summary.rigidity_lost_intervals.clone(),
        processes: trend.clone(),
        samples: monitor.samples.clone(),
        chaos: opts.chaos,
        faults: restarts.clone(),
        shared_memory_files: SharedMemoryFiles {
            before: shm_before.len(),
            after: shm_after.len(),
            left_by_the_run: leftover.iter().map(|f| f.to_string()).collect(),
        },
        limits: SoakLimits {
            max_deadline_misses: args.max_deadline_misses,
            max_runtime_misses: args.max_runtime_misses,
            max_rejoin_ms: args.max_rejoin_ms,
            max_rss_growth_pct: args.max_rss_growth_pct,
            require_rigid: args.require_rigid,
        },
        passed: failures.is_empty(),
        failures: failures.clone(),
    };
    soak.write(&out.join("soak.json"))?;

    out!("{}", super::run::runtime_table(&outcome));
    outln!(
        "  {:<12} {:>10} {:>10} {:>8} {:>12}",
        "process",
        "rss first",
        "rss last",
        "growth",
        "open files"
    );
    for t in &trend {
        outln!(
            "  {:<12} {:>7} KiB {:>6} KiB {:>7.1}% {:>5} -> {}",
            t.process,
            t.first_rss_kib,
            t.last_rss_kib,
            t.rss_growth_pct,
            t.first_open_files,
            t.last_open_files
        );
    }
    outln!(
        "  shared-memory files: {} before, {} after; wrote soak.json, report.json, latency.json, latency-intervals.hlog in {}",
        shm_before.len(),
        shm_after.len(),
        out.display()
    );
    if failures.is_empty() {
        outln!("  soak passed");
        Ok(ExitCode::SUCCESS)
    } else {
        for f in &failures {
            errln!("  FAILED: {f}");
        }
        bail!("soak failed {} check(s)", failures.len())
    }
}
