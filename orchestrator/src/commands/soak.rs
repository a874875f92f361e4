//! `orchestrator soak`: hours of real-time running, watched and judged.

use crate::cli::SoakArgs;
use anyhow::{anyhow, bail, Result};
use orchestrator::processes::chaos::ChaosSpec;
use orchestrator::runner::bench::set_fields;
use orchestrator::runner::limits::violations;
use orchestrator::runner::limits::Limits;
use orchestrator::runner::run_swarm_monitored;
use orchestrator::runner::soak::{
    shared_memory_files, trends, ProcessTrend, SharedMemoryFiles, SoakMonitor, SoakReport,
    SOAK_SCHEMA_VERSION,
};
use orchestrator::runner::RunOptions;
use orchestrator::units::{parse_duration, seconds};
use orchestrator::{errln, out, outln};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Duration;
use swarm_model::Scenario;
use swarm_runtime::ipc::domain;

/// A soak as its flags describe it, checked before anything starts.
struct SoakPlan {
    duration: Duration,
    status_every: Duration,
    limits: Limits,
    scenario: Scenario,
    /// The scenario's text, its duration set to the soak's.
    text: String,
    out: PathBuf,
    opts: RunOptions,
}

impl SoakPlan {
    fn of(args: &SoakArgs) -> Result<SoakPlan> {
        let duration = parse_duration(&args.duration)?;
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
        let limits = super::limits(
            &args.limits,
            args.process.require_margin,
            args.max_rss_growth_pct,
        )?;
        let (base, text) = super::load_with_text(args.scenario.as_deref(), args.process.actuation)?;
        super::require_safety_table(args.limits.require_safe, &base)?;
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
        let mut opts = args.process.options(scenario.period_ns())?;
        opts.plots = !args.no_plots;
        opts.chaos = args.chaos.as_deref().map(ChaosSpec::parse).transpose()?;
        Ok(SoakPlan {
            duration,
            status_every,
            limits,
            scenario,
            text,
            out,
            opts,
        })
    }
}

pub fn run(args: &SoakArgs) -> Result<ExitCode> {
    let SoakPlan {
        duration,
        status_every,
        limits,
        scenario,
        text,
        out,
        opts,
    } = SoakPlan::of(args)?;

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
    // Only files of this run's own domain are its own: another run on the host may start or
    // end beside it.
    let run_id = outcome.report.runtime.as_ref().map(|rt| rt.run_id.as_str());
    let (leftover, elsewhere): (Vec<&String>, Vec<&String>) = shm_after
        .iter()
        .filter(|f| !shm_before.contains(f))
        .partition(|f| run_id.is_none_or(|id| domain::holds(id, std::path::Path::new(f.as_str()))));
    let trend = trends(&monitor.samples);
    let summary = &outcome.summary;

    super::margin_warning(&outcome.report);
    let mut failures = violations(&limits, &outcome, Some(&trend));
    let misses = outcome.deadline_misses();
    let split = outcome
        .report
        .runtime
        .as_ref()
        .map(|rt| rt.misses.clone())
        .unwrap_or_default();
    let restarts = &outcome.supervision.restarts;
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
            new_of_other_runs: elsewhere.len(),
        },
        limits,
        passed: failures.is_empty(),
        failures: failures.clone(),
    };
    soak.write(&out.join("soak.json"))?;

    out!("{}", super::run::runtime_table(&outcome));
    print_processes(&trend, shm_before.len(), shm_after.len(), &out);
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

/// Each process's memory and open files, first sample to last, and the shared-memory files.
fn print_processes(trend: &[ProcessTrend], before: usize, after: usize, out: &Path) {
    outln!(
        "  {:<12} {:>10} {:>10} {:>8} {:>12}",
        "process",
        "rss first",
        "rss last",
        "growth",
        "open files"
    );
    for t in trend {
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
        before,
        after,
        out.display()
    );
}
