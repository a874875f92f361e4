//! What a finished run over processes leaves besides `report.json`: `latency.json`, the
//! `.hgrm` files and the plots, each failure noted in the report; the result of a physics process
//! that died without writing one; the agent processes' status files; the streamed time series
//! read back.

use crate::analysis::latency::HgrmError;
use crate::analysis::latency::{self, LatencyReport, LatencySet};
use crate::analysis::plots;
use crate::analysis::plots::PlotError;
use crate::contract::ending::RunEnding;
use crate::contract::report::{AgentProcessStatus, RunReport};
use crate::processes::supervise::Supervision;
use crate::processes::supervise::PHYSICS_SILENT;
use crate::runner::{RunMode, RunOptions};
use agent::status::ProcessStatus;
use physics::DEFAULT_LOCKSTEP_TIMEOUT_MS;
use physics::{Pacing, PhysicsResult, RunStatus};
use std::path::Path;
use swarm_model::Scenario;
use swarm_runtime::files::FileError;

/// Why one output of a run is missing.
#[derive(Debug, thiserror::Error)]
enum OutputError {
    #[error("the physics process did not write it")]
    NotWritten,
    #[error(transparent)]
    File(#[from] FileError),
    #[error(transparent)]
    Hgrm(#[from] HgrmError),
    #[error("cannot draw {file}")]
    Plot {
        file: &'static str,
        #[source]
        source: PlotError,
    },
    /// `timeseries.csv` could not be read back (its error, told).
    #[error("{why}")]
    NoSeries { why: String },
}

/// `timeseries.csv` could not be read back.
#[derive(Debug, thiserror::Error)]
#[error("{}: {source}", path.display())]
pub struct SeriesFileError {
    path: std::path::PathBuf,
    source: swarm_recording::ReadCsvError,
}

fn drawn(file: &'static str, drawn: Result<(), PlotError>) -> Result<Vec<String>, OutputError> {
    drawn
        .map(|()| vec![file.to_string()])
        .map_err(|source| OutputError::Plot { file, source })
}

/// Writes latency.json, the .hgrm files and the plots, noting each that fails in the report's
/// completion; returns the files written.
#[allow(clippy::too_many_arguments)]
pub(crate) fn write_outputs(
    scenario: &Scenario,
    out: &Path,
    opts: &RunOptions,
    title: &str,
    result: &PhysicsResult,
    summary: &swarm_world::RunSummary,
    set: &LatencySet,
    supervision: &Supervision,
    report: &mut RunReport,
) -> Vec<String> {
    let mut files = vec!["report.json".to_string()];
    let completion = &mut report.completion;
    let mut attempt =
        |file: &str, files: &mut Vec<String>, written: Result<Vec<String>, OutputError>| {
            match written {
                Ok(names) => files.extend(names),
                Err(e) => completion.failed(file, &e),
            }
        };
    for (file, present) in [
        ("timeseries.csv", out.join("timeseries.csv").is_file()),
        (
            "latency-intervals.hlog",
            out.join("latency-intervals.hlog").is_file(),
        ),
    ] {
        let missing = Err(OutputError::NotWritten);
        attempt(
            file,
            &mut files,
            if present {
                Ok(vec![file.into()])
            } else {
                missing
            },
        );
    }
    let latency_json = LatencyReport::new(result, set)
        .write(&out.join("latency.json"))
        .map(|()| vec!["latency.json".to_string()])
        .map_err(OutputError::from);
    attempt("latency.json", &mut files, latency_json);
    let run = std::time::Duration::try_from_secs_f64(result.loop_wall_time_s).unwrap_or_default();
    let hgrm = latency::write_all_hgrm(set, run, &out.join("hgrm"))
        .and_then(|mut names| {
            if !supervision.restarts.is_empty() {
                latency::write_hgrm(
                    &latency::rejoin_histogram(&supervision.restarts),
                    &out.join("hgrm/rejoin.hgrm"),
                )?;
                names.push("rejoin.hgrm".into());
            }
            Ok(names.into_iter().map(|n| format!("hgrm/{n}")).collect())
        })
        .map_err(OutputError::from);
    attempt("hgrm/", &mut files, hgrm);
    if opts.plots {
        let deadline_ns = match result.pacing {
            Some(Pacing::Realtime { deadline_ns, .. }) => Some(deadline_ns),
            _ => None,
        };
        let png = drawn(
            "latency.png",
            latency::plot_latency(set, title, deadline_ns, &out.join("latency.png")),
        );
        attempt("latency.png", &mut files, png);
        match read_series(&out.join("timeseries.csv")) {
            Ok(series) => {
                for &view in plots::View::of(scenario) {
                    let t = drawn(
                        view.file(),
                        plots::plot_trajectories(
                            scenario,
                            &series,
                            summary,
                            view,
                            &out.join(view.file()),
                        ),
                    );
                    attempt(view.file(), &mut files, t);
                }
                let e = drawn(
                    "errors.png",
                    plots::plot_errors(scenario, &series, summary, &out.join("errors.png")),
                );
                attempt("errors.png", &mut files, e);
            }
            Err(e) => {
                // Both plots are missing for the one reason.
                let why = swarm_model::errors::DisplayChain(&e).to_string();
                for file in ["trajectories.png", "errors.png"] {
                    let e = OutputError::NoSeries { why: why.clone() };
                    attempt(file, &mut files, Err(e));
                }
            }
        }
    }
    files
}

/// How the run ended.
pub(crate) fn ended(result: &PhysicsResult, supervision: &Supervision) -> RunEnding {
    match result.status {
        RunStatus::Completed => RunEnding::Completed,
        RunStatus::Stopped if supervision.interrupted => RunEnding::StoppedByRequest,
        RunStatus::Stopped => RunEnding::StoppedFromOutside,
        RunStatus::StartupFailed => RunEnding::StartupFailed,
        RunStatus::Died if supervision.physics_hung_since_ns.is_some() => RunEnding::PhysicsHung {
            silent_s: PHYSICS_SILENT.as_secs(),
        },
        RunStatus::Died => RunEnding::PhysicsDied {
            status: crate::processes::launch::describe(supervision.physics_status),
        },
    }
}

/// The result of a physics process that died without writing one: its summary rebuilt from the
/// streamed time series (whole rows only), the ticks those rows cover, no histograms.
pub(crate) fn physics_died(
    scenario: &Scenario,
    out: &Path,
    supervision: &Supervision,
    opts: &RunOptions,
    why: &dyn std::error::Error,
) -> PhysicsResult {
    let series = std::fs::read_to_string(out.join("timeseries.csv"))
        .ok()
        .and_then(|text| swarm_world::TimeSeries::parse_csv(&text).ok())
        .map(|(series, _cut)| series)
        .unwrap_or_default();
    let summary = swarm_world::recorder::summary_from_series(scenario, &series);
    let period_ns = scenario.period_ns();
    let mut result = PhysicsResult::empty(
        RunStatus::Died,
        format!(
            "the physics process ended ({}) without its result: {}",
            crate::processes::launch::describe(supervision.physics_status),
            swarm_model::errors::DisplayChain(why)
        ),
    );
    result.period_ns = period_ns;
    result.steps_planned = scenario.steps();
    result.counts.ticks = summary.ticks;
    // The pacing physics was started with (the orchestrator never changes its lockstep timeout).
    result.pacing = Some(Pacing::new(
        opts.mode == RunMode::Lockstep,
        opts.deadline_us,
        opts.spin_us,
        DEFAULT_LOCKSTEP_TIMEOUT_MS,
        period_ns,
        scenario.simulation.actuation,
    ));
    result.summary = Some(summary);
    result
}

pub(crate) fn read_process_statuses(dir: &Path, processes: usize) -> Vec<AgentProcessStatus> {
    (0..processes)
        .map(
            |h| match ProcessStatus::read(&ProcessStatus::path(dir, h)) {
                Ok(status) => AgentProcessStatus::Reported(status),
                Err(e) => AgentProcessStatus::Missing {
                    process: h,
                    missing: swarm_model::errors::DisplayChain(&e).to_string(),
                },
            },
        )
        .collect()
}

/// Reads `timeseries.csv` back for the plots, a line at a time and thinned to the rows they
/// need (a long run's file may not fit in memory); a last row cut short is dropped.
pub fn read_series(path: &Path) -> Result<swarm_world::TimeSeries, SeriesFileError> {
    swarm_recording::read_thinned(path, swarm_world::timeseries::plot_rows)
        .map(|(series, _cut)| series)
        .map_err(|source| SeriesFileError {
            path: path.to_path_buf(),
            source,
        })
}
