//! Parameter sweeps: one scenario (or generated swarm) run in process over a grid of field values
//! or random draws, spread over the machine's cores, one row of figures per run. A run that
//! fails (a value its scenario refuses, a panic) is a row with its error; the sweep goes on.

pub mod axis;
pub mod edit;
pub mod table;

use crate::contract::ending::RunKind;
use crate::contract::report::RunReport;
use crate::generate::{generate, SwarmSpec};
pub use axis::{Axis, Scalar};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::mpsc;
use std::time::{Duration, Instant};
use swarm_model::Scenario;

#[derive(Debug, thiserror::Error)]
pub enum SweepError {
    #[error("--set {argument}: {rule}")]
    Set { argument: String, rule: String },
    #[error("--set {field}: {rule}")]
    Field { field: String, rule: String },
    #[error("a sweep of more than {limit} runs is refused")]
    TooManyRuns { limit: usize },
    #[error("{0}")]
    Base(String),
    #[error("the first run's scenario does not read: {0} (check the --set fields)")]
    FirstRun(String),
}

/// What every run starts from.
#[derive(Clone, Debug)]
pub enum Base {
    /// A scenario's TOML (and where it came from, for messages).
    Scenario { text: String, origin: String },
    /// A generated swarm: `generate.*` and `seed` fields set the generator, the rest the
    /// scenario it writes.
    Generated(SwarmSpec),
}

impl Base {
    /// What a sweep over `axes` starts from: the scenario `given` (its TOML and where it came
    /// from); without one, generated swarms when a generator parameter is swept, else the
    /// paper's case (iii).
    pub fn of(given: Option<(String, String)>, axes: &[Axis]) -> Base {
        let generated = axes
            .iter()
            .any(|a| edit::generator_parameter(&a.field).is_some());
        match given {
            Some((text, origin)) => Base::Scenario { text, origin },
            None if generated => Base::Generated(edit::default_swarm()),
            None => Base::Scenario {
                text: swarm_model::DEFAULT_SCENARIO.into(),
                origin: swarm_model::DEFAULT_SCENARIO_ORIGIN.into(),
            },
        }
    }
}

/// A sweep: the base, the fields it varies and their values, run by run.
#[derive(Clone, Debug)]
pub struct Sweep {
    pub base: Base,
    pub axes: Vec<Axis>,
    /// Each run's values, in the order of `axes`.
    pub runs: Vec<Vec<Scalar>>,
}

/// Why a run's scenario could not be built: a field no scenario has (the sweep's mistake), or
/// a value this scenario refuses (that run's row).
enum RunFailure {
    NoSuchField(String),
    Refused(String),
}

/// How one run went.
#[derive(Clone, Debug)]
pub struct RunRow {
    pub index: usize,
    pub values: Vec<Scalar>,
    /// The report's figures (name, value), or why there are none.
    pub outcome: Result<Vec<(String, serde_json::Value)>, String>,
    /// False for a run the sweep stopped before it began.
    pub ran: bool,
}

/// Where a sweep is: runs done, failed, the time since it began and an estimate of what is left.
#[derive(Clone, Copy, Debug)]
pub struct Progress {
    pub done: usize,
    pub failed: usize,
    pub total: usize,
    pub elapsed: Duration,
    pub left: Option<Duration>,
}

impl Sweep {
    /// A sweep over `axes` from `base`: their grid, or `draws` random draws from `seed`. The
    /// first run's scenario is built here, so a field no scenario has is refused before any
    /// run.
    pub fn new(
        base: Base,
        axes: Vec<Axis>,
        draws: Option<(usize, u64)>,
    ) -> Result<Sweep, SweepError> {
        let generated = axes
            .iter()
            .any(|a| edit::generator_parameter(&a.field).is_some());
        // Generator parameters over a generated file: it is generated again with its own
        // flags, the swept ones changed.
        let base = match base {
            Base::Scenario { text, origin } if generated => match edit::generator_of(&text) {
                Some(spec) => Base::Generated(spec),
                None => {
                    return Err(SweepError::Base(format!(
                        "generator parameters (generate.*, seed) sweep generated swarms: {origin} \
                         was not written by `orchestrator generate`, so it has none to vary"
                    )))
                }
            },
            base => base,
        };
        let runs = match draws {
            Some((n, seed)) => axis::random(&axes, n, seed)?,
            None => axis::grid(&axes)?,
        };
        let sweep = Sweep { base, axes, runs };
        if let Some(first) = sweep.runs.first() {
            // A value the scenario refuses is that run's row; a field that is not there is
            // refused for the whole sweep, before any run.
            if let Err(RunFailure::NoSuchField(e)) = sweep.build(first) {
                return Err(SweepError::FirstRun(e));
            }
        }
        Ok(sweep)
    }

    /// The scenario of a run with `values`; the error as the CLI words it.
    pub fn scenario(&self, values: &[Scalar]) -> Result<Scenario, String> {
        self.build(values).map_err(|f| match f {
            RunFailure::NoSuchField(e) | RunFailure::Refused(e) => e,
        })
    }

    fn build(&self, values: &[Scalar]) -> Result<Scenario, RunFailure> {
        let (text, origin) = self.text(values)?;
        Scenario::from_toml(&text, &origin).map_err(|e| match e {
            swarm_model::ScenarioError::Parse { ref message, .. } => {
                let text = format!("{e}: {message}");
                // serde's words for a field the scenario does not have.
                if message.contains("unknown field") {
                    RunFailure::NoSuchField(text)
                } else {
                    RunFailure::Refused(text)
                }
            }
            other => RunFailure::Refused(other.to_string()),
        })
    }

    fn text(&self, values: &[Scalar]) -> Result<(String, String), RunFailure> {
        let (base_text, origin) = match &self.base {
            Base::Scenario { text, origin } => (text.clone(), origin.clone()),
            Base::Generated(spec) => {
                let mut spec = spec.clone();
                for (a, v) in self.axes.iter().zip(values) {
                    if let Some(name) = edit::generator_parameter(&a.field) {
                        edit::set_generator(&mut spec, name, v).map_err(RunFailure::Refused)?;
                    }
                }
                let text = generate(&spec).map_err(|e| RunFailure::Refused(e.to_string()))?;
                (text, format!("generated swarm (seed {})", spec.seed))
            }
        };
        let scenario_fields: Vec<(&Axis, &Scalar)> = self
            .axes
            .iter()
            .zip(values)
            .filter(|(a, _)| edit::generator_parameter(&a.field).is_none())
            .collect();
        if scenario_fields.is_empty() {
            return Ok((base_text, origin));
        }
        let mut table: toml::Table = base_text.parse().map_err(|e: toml::de::Error| {
            RunFailure::Refused(format!("{origin}: {}", e.message()))
        })?;
        for (a, v) in scenario_fields {
            edit::set_field(&mut table, &a.field, &v.to_toml())
                .map_err(|e| RunFailure::NoSuchField(e.to_string()))?;
        }
        let text = toml::to_string(&table).map_err(|e| RunFailure::Refused(e.to_string()))?;
        Ok((text, format!("{origin} (swept)")))
    }

    /// Runs every run on `jobs` threads, calling `progress` after each, until `stop` says to
    /// stop (no run is cut short: those not begun are rows that did not run); the rows in run
    /// order.
    pub fn run(
        &self,
        jobs: usize,
        stop: &(dyn Fn() -> bool + Sync),
        mut progress: impl FnMut(Progress),
    ) -> Vec<RunRow> {
        let total = self.runs.len();
        let next = AtomicUsize::new(0);
        let started = Instant::now();
        let mut rows: Vec<Option<RunRow>> = vec![None; total];
        let (mut done, mut failed) = (0, 0);
        let mut take = |row: RunRow, rows: &mut Vec<Option<RunRow>>| {
            done += 1;
            failed += usize::from(row.outcome.is_err());
            let index = row.index;
            rows[index] = Some(row);
            let elapsed = started.elapsed();
            let left = (done < total).then(|| elapsed.mul_f64((total - done) as f64 / done as f64));
            progress(Progress {
                done,
                failed,
                total,
                elapsed,
                left,
            });
        };
        let mut workers = 0;
        std::thread::scope(|scope| {
            let (send, receive) = mpsc::channel::<RunRow>();
            for _ in 0..jobs.clamp(1, total.max(1)) {
                let (send, next) = (send.clone(), &next);
                let worker = move || loop {
                    let index = next.fetch_add(1, Ordering::Relaxed);
                    if index >= total || stop() || send.send(self.run_at(index)).is_err() {
                        break;
                    }
                };
                let spawned = std::thread::Builder::new()
                    .name("sweep".into())
                    .spawn_scoped(scope, worker);
                workers += usize::from(spawned.is_ok());
            }
            drop(send);
            for row in receive {
                take(row, &mut rows);
            }
        });
        // No thread to be had: the runs one after the other here.
        if workers == 0 {
            for index in 0..total {
                if stop() {
                    break;
                }
                take(self.run_at(index), &mut rows);
            }
        }
        rows.into_iter()
            .enumerate()
            .map(|(index, row)| {
                row.unwrap_or_else(|| RunRow {
                    index,
                    values: self.runs[index].clone(),
                    outcome: Err("not run: the sweep was stopped first".into()),
                    ran: false,
                })
            })
            .collect()
    }

    /// Run `index` alone (as a worker of a distributed sweep runs it).
    pub fn run_at(&self, index: usize) -> RunRow {
        let (values, outcome) = match self.runs.get(index) {
            Some(values) => (values.clone(), self.run_one(values)),
            None => (
                Vec::new(),
                Err(format!(
                    "the sweep has {} runs: there is no run {index}",
                    self.runs.len()
                )),
            ),
        };
        RunRow {
            index,
            values,
            outcome,
            ran: true,
        }
    }

    /// One run, in process; a panic is its error.
    fn run_one(&self, values: &[Scalar]) -> Result<Vec<(String, serde_json::Value)>, String> {
        let scenario = self.scenario(values)?;
        let started = Instant::now();
        let simulated = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            crate::sim::simulate(&scenario, |_| {})
        }))
        .map_err(|panic| {
            let why = panic
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| panic.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_default();
            format!("the run panicked: {why}")
        })?
        .map_err(|e| e.to_string())?;
        let wall = started.elapsed().as_secs_f64();
        let report = RunReport::new(&scenario, &simulated.summary, RunKind::Sim, wall);
        let json = serde_json::to_value(&report).map_err(|e| e.to_string())?;
        Ok(table::figures(&json))
    }
}
