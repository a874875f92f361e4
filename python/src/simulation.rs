//! `simulate`: the in-process simulator of `orchestrator sim`, its time series as numpy arrays
//! and its report as the dict report.json holds.

use crate::scenario::Scenario;
use numpy::ndarray::{Array1, Array2, Array3};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArray3, PyUntypedArrayMethods};
use orchestrator::contract::ending::RunKind;
use orchestrator::contract::report::RunReport;
use orchestrator::sim::{simulate_recorded, SimRecording};
use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use swarm_world::TimeSeries;

/// What a simulation produced: one row every `simulation.record_period` and the final state,
/// agents in the scenario's order.
#[pyclass(module = "swarm_formation", get_all, frozen)]
pub struct Simulation {
    /// `(T,)` seconds.
    t: Py<PyArray1<f64>>,
    /// `(T, N, d)` metres.
    positions: Py<PyArray3<f64>>,
    /// `(T, N, d)` m/s.
    velocities: Py<PyArray3<f64>>,
    /// `(T, F)` each follower's mode (0 bearing, 1 rigidity, 2 leader), followers in `follower_ids`.
    modes: Py<PyArray2<u8>>,
    /// `(T,)` `log10 |det B_ff|` (floored at -16) and `lambda_min` of `B_ff`.
    log10_det: Py<PyArray1<f64>>,
    lambda_min: Py<PyArray1<f64>>,
    /// `(T,)` mean formation and bearing errors.
    formation_error: Py<PyArray1<f64>>,
    bearing_error: Py<PyArray1<f64>>,
    agent_ids: Vec<u32>,
    follower_ids: Vec<u32>,
    /// report.json as a dict.
    report: Py<PyDict>,
}

#[pymethods]
impl Simulation {
    fn __repr__(&self, py: Python<'_>) -> String {
        let shape = self.positions.bind(py).shape().to_vec();
        format!(
            "Simulation(rows={}, agents={}, dimension={})",
            shape[0], shape[1], shape[2]
        )
    }
}

/// Simulates `scenario` (a `Scenario`, a path, a TOML string or a dict) to its end, as
/// `orchestrator sim` does, bit for bit; Python's other threads run meanwhile.
#[pyfunction]
pub fn simulate(py: Python<'_>, scenario: &Bound<'_, PyAny>) -> PyResult<Simulation> {
    let resolved = Scenario::coerce(scenario)?.resolved()?;
    let recording = SimRecording {
        velocities: true,
        ..SimRecording::default()
    };
    let run = py
        .detach(|| {
            simulate_recorded(
                &resolved,
                &agent::factory::PaperControllers,
                recording,
                |_| {},
            )
        })
        .map_err(|e| PyRuntimeError::new_err(crate::message(&e)))?;
    let report = RunReport::new(
        &resolved,
        &run.summary,
        RunKind::Sim,
        run.elapsed.as_secs_f64(),
    );
    let json =
        serde_json::to_string(&report).map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
    let report = py
        .import("json")?
        .call_method1("loads", (json,))?
        .cast_into::<PyDict>()?;
    let agent_ids: Vec<u32> = resolved.agents.iter().map(|a| a.id).collect();
    let follower_ids: Vec<u32> = resolved
        .follower_indices()
        .iter()
        .map(|&i| resolved.agents[i].id)
        .collect();
    let d = resolved.dimension.components();
    let series = &run.series;
    let index = series.index();
    let column = |name: &str| index.get(name);
    let rows = series.rows.len();
    let scalar = |name: &str| -> PyResult<Array1<f64>> {
        let c = column(name).ok_or_else(|| missing(name))?;
        Ok(series.rows.iter().map(|r| r[c]).collect())
    };
    let positions = positions(series, &agent_ids, d)?;
    let velocities = Array3::from_shape_vec(
        (run.velocities.len(), agent_ids.len(), d),
        run.velocities.concat(),
    )
    .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
    let mode_columns: Vec<usize> = follower_ids
        .iter()
        .map(|id| column(&format!("mode_{id}")).ok_or_else(|| missing(&format!("mode_{id}"))))
        .collect::<PyResult<_>>()?;
    let modes = Array2::from_shape_fn((rows, mode_columns.len()), |(r, k)| {
        series.rows[r][mode_columns[k]] as u8
    });
    Ok(Simulation {
        t: scalar("t")?.into_pyarray(py).unbind(),
        positions: positions.into_pyarray(py).unbind(),
        velocities: velocities.into_pyarray(py).unbind(),
        modes: modes.into_pyarray(py).unbind(),
        log10_det: scalar("log10_det_bff")?.into_pyarray(py).unbind(),
        lambda_min: scalar("lambda_min_bff")?.into_pyarray(py).unbind(),
        formation_error: scalar("formation_error_mean")?.into_pyarray(py).unbind(),
        bearing_error: scalar("bearing_error_mean")?.into_pyarray(py).unbind(),
        agent_ids,
        follower_ids,
        report: report.unbind(),
    })
}

/// `(T, N, d)` from the `x_<id>`, `y_<id>` (and `z_<id>`) columns.
fn positions(series: &TimeSeries, ids: &[u32], d: usize) -> PyResult<Array3<f64>> {
    let index = series.index();
    let mut columns = Vec::with_capacity(ids.len() * d);
    for id in ids {
        for axis in ["x", "y", "z"].iter().take(d) {
            let name = format!("{axis}_{id}");
            columns.push(index.get(&name).ok_or_else(|| missing(&name))?);
        }
    }
    Ok(Array3::from_shape_fn(
        (series.rows.len(), ids.len(), d),
        |(r, a, k)| series.rows[r][columns[a * d + k]],
    ))
}

fn missing(name: &str) -> PyErr {
    PyRuntimeError::new_err(format!("the time series has no column {name}"))
}
