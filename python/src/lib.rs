//! `swarm_formation._native`: the project's crates seen from Python. Scenarios are loaded,
//! edited and checked with the CLI's own rules and words; `simulate` runs the in-process
//! simulator `orchestrator sim` runs and hands its time series over as numpy arrays; a
//! `Controller` is one agent's controller, stepped on measurements a user writes.

use pyo3::prelude::*;

mod controller;
mod convert;
mod recording;
mod scenario;
mod simulation;
mod sweep;

pyo3::create_exception!(
    swarm_formation,
    ScenarioError,
    pyo3::exceptions::PyValueError,
    "A scenario that does not parse or breaks a rule; the message is the CLI's."
);

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("ScenarioError", m.py().get_type::<ScenarioError>())?;
    m.add_class::<scenario::Scenario>()?;
    m.add_class::<simulation::Simulation>()?;
    m.add_class::<controller::Controller>()?;
    m.add_function(wrap_pyfunction!(simulation::simulate, m)?)?;
    m.add_function(wrap_pyfunction!(recording::read_recording, m)?)?;
    m.add_function(wrap_pyfunction!(sweep::sweep_size, m)?)?;
    m.add_function(wrap_pyfunction!(sweep::sweep_rows, m)?)?;
    m.add_function(wrap_pyfunction!(sweep::sweep_run, m)?)?;
    Ok(())
}

/// An error and its causes, as the CLI prints them (`error: a: b`).
pub(crate) fn message(e: &dyn std::error::Error) -> String {
    let mut text = e.to_string();
    let mut cause = e.source();
    while let Some(c) = cause {
        text.push_str(": ");
        text.push_str(&c.to_string());
        cause = c.source();
    }
    text
}
