//! `read_recording`: a `recording.mcap` (of `sim --record`, `run --record` or `soak`) as numpy
//! arrays, read through the project's own reader (the file's structure checked first).

use numpy::ndarray::{Array1, Array2, Array3};
use numpy::IntoPyArray;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::path::PathBuf;
use swarm_recording::reader::Recorded;
use swarm_recording::Recording;

/// The recording at `path` as a dict of arrays: the world's states (`state_tick` `(S,)`,
/// `state_t` `(S,)`, `positions` and `velocities` `(S, N, 3)`, agents in `agent_ids` order) and
/// every command physics received (`command_tick`, `command_agent`, `command_accepted` `(C,)`,
/// `command_input` `(C, 3)`), plus `measurements`, how many measurements it holds.
#[pyfunction]
pub fn read_recording<'py>(py: Python<'py>, path: PathBuf) -> PyResult<Bound<'py, PyDict>> {
    let fail = |e: swarm_recording::reader::ReadError| PyValueError::new_err(crate::message(&e));
    let recording = Recording::open(&path).map_err(fail)?;
    let mut ids: Vec<u32> = Vec::new();
    let (mut ticks, mut times, mut positions, mut velocities) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let (mut c_tick, mut c_agent, mut c_ok, mut c_input) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let mut measurements = 0u64;
    for entry in recording.messages().map_err(fail)? {
        match entry.map_err(fail)?.message {
            Recorded::State(s) => {
                if ids.is_empty() {
                    ids = s.bodies.iter().map(|(id, _)| *id).collect();
                }
                if s.bodies.len() != ids.len() {
                    return Err(PyValueError::new_err(format!(
                        "{}: the state of tick {} has {} bodies, the first had {}",
                        path.display(),
                        s.tick,
                        s.bodies.len(),
                        ids.len()
                    )));
                }
                ticks.push(s.tick);
                times.push(s.time);
                for (_, b) in &s.bodies {
                    positions.extend_from_slice(b.position().as_slice());
                    velocities.extend_from_slice(b.velocity().as_slice());
                }
            }
            Recorded::Command(c) => {
                c_tick.push(c.tick);
                c_agent.push(c.agent_id);
                c_ok.push(c.verdict.is_ok());
                c_input.extend_from_slice(&c.command.input);
            }
            Recorded::Measurement(_) => measurements += 1,
            Recorded::Tick(_) => {}
        }
    }
    let shape3 = |data: Vec<f64>| {
        Array3::from_shape_vec((ticks.len(), ids.len(), 3), data)
            .map_err(|e| PyValueError::new_err(e.to_string()))
    };
    let out = PyDict::new(py);
    out.set_item("agent_ids", ids.clone())?;
    out.set_item("state_tick", Array1::from(ticks.clone()).into_pyarray(py))?;
    out.set_item("state_t", Array1::from(times).into_pyarray(py))?;
    out.set_item("positions", shape3(positions)?.into_pyarray(py))?;
    out.set_item("velocities", shape3(velocities)?.into_pyarray(py))?;
    out.set_item("command_tick", Array1::from(c_tick).into_pyarray(py))?;
    out.set_item("command_agent", Array1::from(c_agent).into_pyarray(py))?;
    out.set_item("command_accepted", Array1::from(c_ok).into_pyarray(py))?;
    let commands = c_input.len() / 3;
    let inputs = Array2::from_shape_vec((commands, 3), c_input)
        .map_err(|e| PyValueError::new_err(e.to_string()))?;
    out.set_item("command_input", inputs.into_pyarray(py))?;
    out.set_item("measurements", measurements)?;
    Ok(out)
}
