//! `orchestrator bench`: runtime overhead against controller cost, over processes.

use crate::cli::BenchArgs;
use anyhow::{bail, Context, Result};
use orchestrator::processes::cyclictest::{self, CyclictestReport};
use orchestrator::runner::bench::RemoteBench;
use orchestrator::runner::bench::{
    run_bench, table, BenchPlan, BenchReport, Machine, BENCH_SCHEMA_VERSION,
};
use orchestrator::swarms::lattice_toml;
use orchestrator::{errln, out};
use std::path::PathBuf;
use std::process::ExitCode;
use swarm_model::scenario::Actuation;
use swarm_model::Scenario;

pub fn run(args: &BenchArgs) -> Result<ExitCode> {
    if !(args.rate_hz.is_finite() && args.rate_hz >= 1.0 && args.rate_hz <= 20_000.0) {
        bail!("--rate-hz is {}: it must lie in [1, 20000]", args.rate_hz);
    }
    if !(args.duration_s.is_finite() && args.duration_s > 0.0) {
        bail!(
            "--duration-s is {}: it must be a positive number of seconds",
            args.duration_s
        );
    }
    let (name, scenario, base) = bench_swarm(args)?;
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("out").join(format!("bench-{name}")));
    let period_us = 1e6 / args.rate_hz;
    let opts = args.process.options((period_us * 1e3) as u64)?;
    let deadline_us = args.process.deadline_us.map_or(
        match scenario.simulation.actuation {
            Actuation::AtSample => period_us / 2.0,
            Actuation::NextTick => period_us,
        },
        |d| d as f64,
    );
    let machine = Machine::read();
    errln!(
        "bench {name}: {} for {} s each at {} Hz on {} ({} cores)",
        args.variants
            .iter()
            .map(|v| format!("{v:?}").to_lowercase())
            .collect::<Vec<_>>()
            .join(", "),
        args.duration_s,
        args.rate_hz,
        machine.cpu,
        machine.cores
    );
    let cyclictest = cyclictest_first(args, &opts, period_us, deadline_us)?;
    let remote = args.remote_counts.as_ref().map(|counts| RemoteBench {
        counts: counts.clone(),
        link: args.process.link.clone(),
        shape: args.process.link_shape,
        keys: args.process.link_keys_source(),
    });
    let plan = BenchPlan {
        base: &base,
        rate_hz: args.rate_hz,
        duration_s: args.duration_s,
        variants: &args.variants,
        opts: &opts,
        remote: remote.as_ref(),
    };
    let rows = run_bench(&plan, &out, |r| {
        errln!(
            "  {:?}: {} misses, tick p99 {:.0} us, max {:.0} us, CPU {:.0} %",
            r.variant,
            r.deadline_misses,
            r.tick_p99_us,
            r.tick_max_us,
            r.cpu_pct_of_one_core
        );
    })?;
    let mut text = table(&machine, &rows, args.rate_hz, args.duration_s, deadline_us);
    if let Some(c) = &cyclictest {
        text.push_str(&cyclictest_lines(c));
    }
    out!("{text}");
    // Each variant's margin, warned of; --require-margin fails the bench on any.
    let mut margin_failures = Vec::new();
    for r in rows.iter().filter(|r| r.margin_need_m[2] > r.delta_safe_m) {
        let what = format!(
            "{}{}: the worst staleness needs {:.4} m of sensing margin, more than delta_safe = {} m",
            r.variant.name(),
            r.remote
                .as_ref()
                .map_or(String::new(), |m| format!(" with {} remote", m.remote_agents)),
            r.margin_need_m[2],
            r.delta_safe_m
        );
        errln!("warning: margin: {what}");
        margin_failures.push(what);
    }
    std::fs::write(out.join("bench.md"), &text)
        .with_context(|| format!("cannot write {}", out.join("bench.md").display()))?;
    BenchReport {
        schema_version: BENCH_SCHEMA_VERSION,
        swarm: name,
        machine,
        rate_hz: args.rate_hz,
        duration_s: args.duration_s,
        deadline_us,
        rows,
        cyclictest,
    }
    .write(&out.join("bench.json"))?;
    if args.process.require_margin && !margin_failures.is_empty() {
        bail!("--require-margin: {}", margin_failures.join("; "));
    }
    Ok(ExitCode::SUCCESS)
}

/// cyclictest's figures, under the table.
fn cyclictest_lines(c: &CyclictestReport) -> String {
    use std::fmt::Write as _;
    let mut s = format!(
        "\ncyclictest before the variants (`{}`): {:.3} % of wake-ups later than the {} us deadline\n",
        c.command,
        100.0 * c.late_fraction,
        c.deadline_us
    );
    for k in &c.cores {
        let _ = writeln!(
            s,
            "  core {}: {} wake-ups, p50 {} us, p99 {} us, p99.9 {} us, max {} us, {} later than the deadline",
            k.core,
            k.count + k.overflows,
            k.p50_us,
            k.p99_us,
            k.p99_9_us,
            k.max_us,
            k.later_than_deadline
        );
    }
    s
}

/// With `--cyclictest`, cyclictest on the run's cores at its period and priority, before the
/// variants.
fn cyclictest_first(
    args: &BenchArgs,
    opts: &orchestrator::runner::RunOptions,
    period_us: f64,
    deadline_us: f64,
) -> Result<Option<CyclictestReport>> {
    Ok(if args.cyclictest {
        if !cyclictest::available() {
            bail!(
                "--cyclictest: cyclictest is not installed here (Debian: apt-get install rt-tests)"
            );
        }
        let cores = opts.pinning.cores();
        errln!(
            "  cyclictest on cores {cores:?} for {} s first",
            args.duration_s.ceil()
        );
        Some(cyclictest::run(
            &cores,
            period_us.round() as u64,
            opts.fifo_priority,
            args.duration_s.ceil() as u64,
            deadline_us.round() as u64,
        )?)
    } else {
        None
    })
}

/// The swarm a bench runs: a lattice of `--agents`, or the scenario given (or embedded), with
/// the actuation the command line asks for.
fn bench_swarm(args: &BenchArgs) -> Result<(String, Scenario, String)> {
    let (name, base) = match args.agents {
        Some(n) => (
            format!("lattice-{n}"),
            lattice_toml(n as usize, args.duration_s, "projection"),
        ),
        None => {
            let (scenario, text) = super::load_with_text(args.scenario.as_deref(), None)?;
            (scenario.name, text)
        }
    };
    let (scenario, base) = super::with_actuation(
        Scenario::from_toml(&base, &name)?,
        base,
        args.process.actuation,
        &name,
    )?;
    Ok((name, scenario, base))
}
