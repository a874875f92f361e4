//! Sweeps from Python: the CLI's `sweep` (the same fields, values and rows), run here on threads
//! or, one run per call, by a distributed engine's workers.

use crate::ScenarioError;
use orchestrator::sweep::{Axis, Base, RunRow, Scalar, Sweep};
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// The sweep of `sets` (`FIELD=VALUES`, as `--set` takes them) from the scenario `base` (TOML
/// text; `None`: the paper's case (iii), or generated swarms when a generator field is set).
fn plan(
    base: Option<String>,
    sets: &[String],
    draws: Option<usize>,
    draw_seed: u64,
) -> PyResult<Sweep> {
    let fail = |e: orchestrator::sweep::SweepError| ScenarioError::new_err(e.to_string());
    let axes = sets
        .iter()
        .map(|s| Axis::parse(s))
        .collect::<Result<Vec<_>, _>>()
        .map_err(fail)?;
    let base = Base::of(base.map(|text| (text, "<python>".into())), &axes);
    Sweep::new(base, axes, draws.map(|n| (n, draw_seed))).map_err(fail)
}

/// How many runs the sweep has.
#[pyfunction]
#[pyo3(signature = (base, sets, draws = None, draw_seed = 1))]
pub fn sweep_size(
    base: Option<String>,
    sets: Vec<String>,
    draws: Option<usize>,
    draw_seed: u64,
) -> PyResult<usize> {
    Ok(plan(base, &sets, draws, draw_seed)?.runs.len())
}

/// Every run of the sweep on `jobs` threads (the GIL released), as rows.
#[pyfunction]
#[pyo3(signature = (base, sets, jobs, draws = None, draw_seed = 1))]
pub fn sweep_rows<'py>(
    py: Python<'py>,
    base: Option<String>,
    sets: Vec<String>,
    jobs: usize,
    draws: Option<usize>,
    draw_seed: u64,
) -> PyResult<Vec<Bound<'py, PyDict>>> {
    let sweep = plan(base, &sets, draws, draw_seed)?;
    let rows = py.detach(|| sweep.run(jobs.max(1), &|| false, |_| {}));
    rows.iter().map(|r| row_dict(py, &sweep, r)).collect()
}

/// Run `index` of the sweep alone: what one worker of a distributed sweep computes.
#[pyfunction]
#[pyo3(signature = (base, sets, index, draws = None, draw_seed = 1))]
pub fn sweep_run<'py>(
    py: Python<'py>,
    base: Option<String>,
    sets: Vec<String>,
    index: usize,
    draws: Option<usize>,
    draw_seed: u64,
) -> PyResult<Bound<'py, PyDict>> {
    let sweep = plan(base, &sets, draws, draw_seed)?;
    let row = py.detach(|| sweep.run_at(index));
    row_dict(py, &sweep, &row)
}

/// A row of sweep.csv as a dict: `run`, the swept fields, `status`, `error`, the figures.
fn row_dict<'py>(py: Python<'py>, sweep: &Sweep, row: &RunRow) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("run", row.index)?;
    for (axis, value) in sweep.axes.iter().zip(&row.values) {
        match value {
            Scalar::Integer(i) => d.set_item(&axis.field, i)?,
            Scalar::Float(x) => d.set_item(&axis.field, x)?,
            Scalar::Bool(b) => d.set_item(&axis.field, b)?,
            Scalar::Text(t) => d.set_item(&axis.field, t)?,
        }
    }
    match &row.outcome {
        Ok(figures) => {
            d.set_item("status", "ok")?;
            d.set_item("error", py.None())?;
            for (name, value) in figures {
                match value {
                    serde_json::Value::Number(n) => match n.as_i64() {
                        Some(i) => d.set_item(name, i)?,
                        None => d.set_item(name, n.as_f64())?,
                    },
                    serde_json::Value::String(s) => d.set_item(name, s)?,
                    _ => d.set_item(name, py.None())?,
                }
            }
        }
        Err(e) => {
            d.set_item("status", if row.ran { "failed" } else { "not run" })?;
            d.set_item("error", e)?;
        }
    }
    Ok(d)
}
