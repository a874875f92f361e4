//! `orchestrator sim`: the in-process simulation and its outputs.

use crate::cli::SimArgs;
use anyhow::{bail, Context, Result};
use orchestrator::analysis::plots;
use orchestrator::contract::ending::RunKind;
use orchestrator::contract::report;
use orchestrator::sim;
use orchestrator::{err, errln, out, outln};
use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::{Duration, Instant};
use swarm_model::Scenario;
use swarm_recording::{FlightRecorder, RECORDING_FILE};

pub fn run(args: &SimArgs) -> Result<ExitCode> {
    let (scenario, text) = super::load_with_text(args.scenario.as_deref(), args.actuation)?;
    super::require_safety_table(args.require_safe, &scenario)?;
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("out").join(&scenario.name));
    orchestrator::runner::prepare_output_folder(&out)?;
    let reservation = swarm_runtime::files::Reservation::hold(
        &out,
        orchestrator::runner::report_reserve_bytes(&scenario),
    )?;

    let flight = match args.record {
        Some(mode) => Some(FlightRecorder::create(
            &out.join(RECORDING_FILE),
            &scenario,
            &text,
            mode,
            RunKind::Sim.name(),
        )?),
        None => None,
    };
    let csv_path = out.join("timeseries.csv");
    if let Some(pace) = args.pace.filter(|p| !(p.is_finite() && *p > 0.0)) {
        bail!("--pace {pace}: it must be a positive number of simulated seconds per second");
    }
    let live = start_live(&args.live, &scenario, args.quiet)?;
    let mut output =
        simulate_with_progress(&scenario, (flight, live, args.pace), &csv_path, args.quiet)?;
    let wall = output.elapsed.as_secs_f64();

    // The time series was streamed during the run. If it failed (a full disk), the incomplete
    // file goes before anything else is written: it would read as a shorter run, and its space
    // is what the report needs.
    let csv = match output.csv_error.take() {
        Some(e) => {
            let _ = std::fs::remove_file(&csv_path);
            Err(anyhow::Error::new(e))
        }
        None => Ok(()),
    };
    // The report next, so it exists whatever fails after; again at the end with what failed.
    let report_path = out.join("report.json");
    reservation.release();
    let mut report = report::RunReport::new(&scenario, &output.summary, RunKind::Sim, wall);
    report.write(&report_path)?;
    let mut written = vec!["report.json"];
    write_sim_files(
        args,
        &scenario,
        &output,
        csv,
        &out,
        &mut report,
        &mut written,
    );
    if let Some((stats, _)) = output.flight.take() {
        orchestrator::runner::recorded::close(&mut report, &report_path, &out, Some(stats))?;
        if report.recording.as_ref().is_some_and(|s| s.complete) {
            written.push(RECORDING_FILE);
        }
    }
    report.write(&report_path)?;
    if !args.quiet {
        out!(
            "{}",
            report::summary_table(&scenario, &output.summary, wall)
        );
        outln!("  wrote {} in {}", written.join(", "), out.display());
    }
    if let Some(f) = report.completion.failed_outputs.first() {
        bail!(
            "{} (and {} more output(s)); report.json lists what is missing",
            f.error,
            report.completion.failed_outputs.len() - 1
        );
    }
    if let Some(why) = output
        .summary
        .safety
        .violation()
        .filter(|_| args.require_safe)
    {
        bail!("{why} (--require-safe; report.json has the figures)");
    }
    Ok(ExitCode::SUCCESS)
}

/// Runs the simulation, streaming the time series to `csv_path`, and shows its progress on
/// standard error unless `quiet`: in place on a terminal, every 5 s in a log.
fn simulate_with_progress(
    scenario: &Scenario,
    (flight, live, pace): (
        Option<FlightRecorder>,
        Option<swarm_live::LiveView>,
        Option<f64>,
    ),
    csv_path: &Path,
    quiet: bool,
) -> Result<sim::SimulationOutput> {
    let terminal = std::io::stderr().is_terminal();
    let started = Instant::now();
    let mut last_print = Instant::now();
    let duration = scenario.simulation.duration;
    let output = sim::simulate_recorded(
        scenario,
        &agent::factory::PaperControllers,
        sim::SimRecording {
            flight,
            csv: Some(csv_path.to_path_buf()),
            placement: sim::RecorderPlacement::Auto,
            velocities: false,
            live,
            pace,
        },
        |fraction| {
            // Long runs show progress: in place on a terminal, every 5 s in a log.
            let every = if terminal {
                Duration::from_millis(200)
            } else {
                Duration::from_secs(5)
            };
            if quiet || started.elapsed() < Duration::from_secs(1) || last_print.elapsed() < every {
                return;
            }
            last_print = Instant::now();
            let line = format!(
                "simulating {}: {:5.1} % (t = {:.1} of {:.1} s)",
                scenario.name,
                100.0 * fraction,
                fraction * duration,
                duration
            );
            if terminal {
                err!("\r{line}");
                let _ = std::io::stderr().flush();
            } else {
                errln!("{line}");
            }
        },
    )?;
    if terminal && !quiet && started.elapsed() >= Duration::from_secs(1) {
        errln!();
    }
    Ok(output)
}

/// The time series' outcome and the plots: each written is added to `written`; each that failed
/// is removed (an incomplete file would read as a shorter run) and noted in the report.
fn write_sim_files(
    args: &SimArgs,
    scenario: &Scenario,
    output: &sim::SimulationOutput,
    csv: Result<()>,
    out: &Path,
    report: &mut report::RunReport,
    written: &mut Vec<&'static str>,
) {
    let mut outputs: Vec<(&str, Result<()>)> = vec![("timeseries.csv", csv)];
    if !args.no_plots {
        for &view in plots::View::of(scenario) {
            outputs.push((
                view.file(),
                plots::plot_trajectories(
                    scenario,
                    &output.series,
                    &output.summary,
                    view,
                    &out.join(view.file()),
                )
                .with_context(|| format!("cannot draw {}", view.file())),
            ));
        }
        outputs.push((
            "errors.png",
            plots::plot_errors(
                scenario,
                &output.series,
                &output.summary,
                &out.join("errors.png"),
            )
            .context("cannot draw errors.png"),
        ));
    }
    for (file, result) in outputs {
        match result {
            Ok(()) => written.push(file),
            Err(e) => {
                // An incomplete file would read as a shorter run: it goes, and the report says.
                let _ = std::fs::remove_file(out.join(file));
                report
                    .completion
                    .failed(file, e.context("the incomplete file was removed").as_ref());
            }
        }
    }
}

/// The live view `args` ask for, started, its address on the terminal.
pub fn start_live(
    args: &crate::cli::LiveArgs,
    scenario: &Scenario,
    quiet: bool,
) -> Result<Option<swarm_live::LiveView>> {
    let Some(options) = args.options()? else {
        return Ok(None);
    };
    let live = swarm_live::LiveView::start(scenario, &options)?;
    if !quiet {
        outln!("{}", super::live_line(&options, live.port()));
    }
    Ok(Some(live))
}
