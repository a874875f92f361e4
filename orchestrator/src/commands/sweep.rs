//! `orchestrator sweep`: a scenario over a grid or random draws of field values, in process on
//! the machine's cores; sweep.csv and sweep.png.

use crate::cli::SweepArgs;
use anyhow::{bail, Context, Result};
use orchestrator::analysis::sweep_plot::{plot_sweep, SweepLabels, SweepPoint};
use orchestrator::sweep::{table, Axis, Base, Progress, RunRow, Scalar, Sweep};
use orchestrator::{err, errln, outln};
use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

pub fn run(args: &SweepArgs) -> Result<ExitCode> {
    let axes = args
        .set
        .iter()
        .map(|s| Axis::parse(s))
        .collect::<Result<Vec<_>, _>>()?;
    let (given, name) = match &args.scenario {
        Some(path) => {
            // Read and checked as `sim` would, so a bad base file is refused as there.
            let scenario = swarm_runtime::files::read_scenario(path)?;
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("cannot read {}", path.display()))?;
            (
                Some((text, path.display().to_string())),
                Some(scenario.name),
            )
        }
        None => (None, None),
    };
    let base = Base::of(given, &axes);
    let name = name.unwrap_or_else(|| match base {
        Base::Generated(_) => "generated".to_string(),
        Base::Scenario { .. } => "paper-case-iii".to_string(),
    });
    if args.draws == Some(0) {
        bail!("--draws is 0: a random sweep needs at least one draw");
    }
    let sweep = Sweep::new(base, axes, args.draws.map(|n| (n, args.draw_seed)))?;
    let jobs = match args.jobs {
        Some(0) => bail!("--jobs is 0: at least one run must go at a time"),
        Some(n) => n,
        None => std::thread::available_parallelism().map_or(1, |n| n.get()),
    };
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("out").join(format!("sweep-{name}")));
    orchestrator::runner::prepare_output_folder(&out)?;
    if !args.quiet {
        outln!(
            "sweep of {}: {} runs, {} at a time",
            name,
            sweep.runs.len(),
            jobs.min(sweep.runs.len())
        );
    }
    // A signal stops the sweep between runs: the rows done are written, and say so.
    swarm_runtime::signals::install_stop_handler();
    let started = Instant::now();
    let rows = sweep.run(
        jobs,
        &swarm_runtime::signals::stop_requested,
        progress_printer(args.quiet),
    );
    let wall = started.elapsed();
    let csv_path = out.join("sweep.csv");
    let mut file = std::io::BufWriter::new(
        std::fs::File::create(&csv_path)
            .with_context(|| format!("cannot create {}", csv_path.display()))?,
    );
    table::write_csv(&mut file, &sweep, &rows)
        .and_then(|()| std::io::Write::flush(&mut file))
        .with_context(|| format!("cannot write {}", csv_path.display()))?;
    let mut written = vec!["sweep.csv"];
    match plot(&sweep, &rows, &args.plot, &name, &out) {
        Ok(()) => written.push("sweep.png"),
        Err(e) => errln!("warning: no sweep.png: {e}"),
    }
    let failed = rows.iter().filter(|r| r.ran && r.outcome.is_err()).count();
    if !args.quiet {
        outln!(
            "{} runs ({} failed) in {:.1} s; wrote {} in {}",
            rows.len(),
            failed,
            wall.as_secs_f64(),
            written.join(", "),
            out.display()
        );
        if let Some(first) = rows.iter().find_map(|r| r.outcome.as_ref().err()) {
            outln!("  first failure: {first}");
        }
    }
    let not_run = rows.iter().filter(|r| !r.ran).count();
    if not_run > 0 {
        errln!(
            "sweep stopped by a signal: {} of {} runs done, {not_run} not run (sweep.csv lists them)",
            rows.len() - not_run,
            rows.len()
        );
        return Ok(ExitCode::from(130));
    }
    if failed == rows.len() && !rows.is_empty() {
        bail!("every run failed; sweep.csv has each error");
    }
    Ok(ExitCode::SUCCESS)
}

/// Progress on standard error: in place on a terminal, every 5 s in a log.
fn progress_printer(quiet: bool) -> impl FnMut(Progress) {
    let terminal = std::io::stderr().is_terminal();
    let mut last = Instant::now();
    move |p: Progress| {
        let every = if terminal {
            Duration::from_millis(200)
        } else {
            Duration::from_secs(5)
        };
        let finished = p.done == p.total;
        if quiet || (!finished && last.elapsed() < every) {
            return;
        }
        last = Instant::now();
        let left = p
            .left
            .map_or(String::new(), |l| format!(", about {} left", clock(l)));
        let line = format!(
            "sweep: {}/{} runs ({} failed), {} elapsed{left}",
            p.done,
            p.total,
            p.failed,
            clock(p.elapsed)
        );
        if terminal {
            err!("\r{line}    ");
            if finished {
                errln!("");
            }
        } else {
            errln!("{line}");
        }
    }
}

fn clock(d: Duration) -> String {
    let s = d.as_secs();
    format!("{}:{:02}:{:02}", s / 3600, s / 60 % 60, s % 60)
}

/// `sweep.png` of `figure` over the first one or two swept fields.
fn plot(
    sweep: &Sweep,
    rows: &[RunRow],
    figure: &str,
    name: &str,
    out: &std::path::Path,
) -> Result<()> {
    let Some(first) = sweep.axes.first() else {
        bail!("nothing swept");
    };
    let second = sweep.axes.get(1);
    // A field of words (solvers, dynamics) is placed by the order its values first appear.
    let mut seen: [Vec<&Scalar>; 2] = [Vec::new(), Vec::new()];
    for r in rows {
        for (axis, order) in seen.iter_mut().enumerate() {
            if let Some(v) = r.values.get(axis).filter(|v| !order.contains(v)) {
                order.push(v);
            }
        }
    }
    let position = |axis: usize, v: &Scalar| -> f64 {
        v.number()
            .unwrap_or_else(|| seen[axis].iter().position(|s| *s == v).unwrap_or(0) as f64)
    };
    let mut points: Vec<SweepPoint> = Vec::new();
    for r in rows {
        let Ok(figures) = &r.outcome else { continue };
        let Some(value) = figures
            .iter()
            .find(|(n, _)| n == figure)
            .and_then(|(_, v)| v.as_f64())
        else {
            continue;
        };
        let y = second.map(|_| position(1, &r.values[1]));
        points.push((position(0, &r.values[0]), y, value));
    }
    if points.is_empty() {
        let known = table::figure_columns(rows);
        bail!(
            "no run has the figure {figure} (--plot takes a column of sweep.csv, e.g. {})",
            known.iter().take(6).cloned().collect::<Vec<_>>().join(", ")
        );
    }
    let title = format!("sweep of {name}: {figure}");
    let labels = SweepLabels {
        title: &title,
        x: &first.field,
        y: second.map(|a| a.field.as_str()),
        figure,
    };
    plot_sweep(&out.join("sweep.png"), &labels, &points)?;
    Ok(())
}
