//! `orchestrator bench`: runtime overhead against controller cost, over processes.

use crate::cli::BenchArgs;
use anyhow::{bail, Context, Result};
use orchestrator::bench::{run_bench, table, BenchReport, Machine, BENCH_SCHEMA_VERSION};
use orchestrator::swarms::lattice_toml;
use orchestrator::{errln, out};
use std::path::PathBuf;
use std::process::ExitCode;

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
    let (name, base) = match args.agents {
        Some(n) => (
            format!("lattice-{n}"),
            lattice_toml(n as usize, args.duration_s, "projection"),
        ),
        None => {
            let (scenario, text) = super::load_with_text(args.scenario.as_deref())?;
            (scenario.name, text)
        }
    };
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("out").join(format!("bench-{name}")));
    let opts = args.process.options()?;
    let period_us = 1e6 / args.rate_hz;
    let deadline_us = args
        .process
        .deadline_us
        .map_or(period_us / 2.0, |d| d as f64);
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
    let rows = run_bench(
        &base,
        args.rate_hz,
        args.duration_s,
        &args.variants,
        &opts,
        &out,
        |r| {
            errln!(
                "  {:?}: {} misses, tick p99 {:.0} us, max {:.0} us, CPU {:.0} %",
                r.variant,
                r.deadline_misses,
                r.tick_p99_us,
                r.tick_max_us,
                r.cpu_pct_of_one_core
            );
        },
    )?;
    let text = table(&machine, &rows, args.rate_hz, args.duration_s, deadline_us);
    out!("{text}");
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
    }
    .write(&out.join("bench.json"))?;
    Ok(ExitCode::SUCCESS)
}
