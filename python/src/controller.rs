//! `Controller`: one agent's controller of a scenario (the one an agent process runs), stepped
//! on a measurement written as a dict, its command read back as a dict.

use crate::scenario::Scenario;
use agent::factory::{ControllerFactory, PaperControllers};
use pyo3::exceptions::{PyKeyError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use swarm_model::messages::{Command, Measurement, NeighbourMeasurement, MESSAGE_FORMAT_VERSION};

/// The controller of agent `agent_id` of `scenario`, as the runtime builds it.
#[pyclass(module = "swarm_formation", unsendable)]
pub struct Controller {
    inner: Box<dyn formation_controller::Controller>,
    id: u32,
    measurement: Box<Measurement>,
    command: Box<Command>,
    tick: u64,
}

#[pymethods]
impl Controller {
    #[new]
    fn new(scenario: &Bound<'_, PyAny>, agent_id: u32) -> PyResult<Controller> {
        let resolved = Scenario::coerce(scenario)?.resolved()?;
        let index = resolved
            .agents
            .iter()
            .position(|a| a.id == agent_id)
            .ok_or_else(|| PyKeyError::new_err(format!("the scenario has no agent {agent_id}")))?;
        let inner = PaperControllers
            .build(&resolved, index)
            .map_err(|e| PyValueError::new_err(crate::message(&e)))?;
        Ok(Controller {
            inner,
            id: agent_id,
            measurement: Box::default(),
            command: Box::default(),
            tick: 0,
        })
    }

    /// One step on `measurement`: `time` (s), `own_velocity` (2 or 3 numbers), optional
    /// `own_position` (a GPS fix; leaders use it), `own_heading` and `own_speed` (a
    /// differential drive's), `tick` (default: one more than the last), `neighbours` (a list of
    /// dicts: `id`, `relative_position` and `relative_velocity`, the neighbour's minus the
    /// robot's, optional `last_input`) and `obstacles` (nearest points relative to the robot).
    /// Returns the command: `input`, `mode`, `target`, `nominal_input`, `barrier`,
    /// `qp_status`, `qp_active` and the other diagnostics.
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        measurement: &Bound<'py, PyDict>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let m = &mut *self.measurement;
        *m = Measurement::default();
        m.format_version = MESSAGE_FORMAT_VERSION;
        m.agent_id = self.id;
        m.tick = match measurement.get_item("tick")? {
            Some(t) => t.extract()?,
            None => self.tick,
        };
        self.tick = m.tick + 1;
        m.time = required(measurement, "time")?.extract()?;
        m.own_velocity = vector(&required(measurement, "own_velocity")?, "own_velocity")?;
        if let Some(p) = measurement
            .get_item("own_position")?
            .filter(|p| !p.is_none())
        {
            m.own_position = vector(&p, "own_position")?;
            m.has_own_position = 1;
        }
        if let Some(h) = measurement.get_item("own_heading")? {
            m.own_heading = h.extract()?;
        }
        if let Some(s) = measurement.get_item("own_speed")? {
            m.own_speed = s.extract()?;
        }
        if let Some(list) = bounded_list(measurement, "neighbours", m.neighbours.len())? {
            for (slot, n) in m.neighbours.iter_mut().zip(list.iter()) {
                let n = n.cast_into::<PyDict>()?;
                *slot = NeighbourMeasurement {
                    id: required(&n, "id")?.extract()?,
                    _reserved: 0,
                    relative_position: vector(
                        &required(&n, "relative_position")?,
                        "relative_position",
                    )?,
                    relative_velocity: vector(
                        &required(&n, "relative_velocity")?,
                        "relative_velocity",
                    )?,
                    last_input: match n.get_item("last_input")? {
                        Some(u) => vector(&u, "last_input")?,
                        None => [0.0; 3],
                    },
                };
            }
            m.neighbour_count = list.len() as u32;
        }
        if let Some(list) = bounded_list(measurement, "obstacles", m.obstacles.len())? {
            for (slot, o) in m.obstacles.iter_mut().zip(list.iter()) {
                *slot = vector(&o, "obstacles")?;
            }
            m.obstacle_count = list.len() as u32;
        }
        let sequence = self.command.sequence + 1;
        self.inner.step(m, &mut self.command);
        self.command.sequence = sequence;
        command_dict(py, &self.command)
    }
}

/// The list at `key`, if given, of at most `capacity` entries (what a measurement holds).
fn bounded_list<'py>(
    dict: &Bound<'py, PyDict>,
    key: &str,
    capacity: usize,
) -> PyResult<Option<Bound<'py, PyList>>> {
    let Some(list) = dict.get_item(key)? else {
        return Ok(None);
    };
    let list = list.cast_into::<PyList>()?;
    if list.len() > capacity {
        return Err(PyValueError::new_err(format!(
            "{key}: {} given, a measurement holds at most {capacity}",
            list.len()
        )));
    }
    Ok(Some(list))
}

fn required<'py>(dict: &Bound<'py, PyDict>, key: &str) -> PyResult<Bound<'py, PyAny>> {
    dict.get_item(key)?
        .ok_or_else(|| PyKeyError::new_err(format!("the measurement needs {key}")))
}

/// Two or three numbers as the wire's three components (`z = 0` in the plane).
fn vector(value: &Bound<'_, PyAny>, name: &str) -> PyResult<[f64; 3]> {
    let v: Vec<f64> = value.extract()?;
    match v.len() {
        2 => Ok([v[0], v[1], 0.0]),
        3 => Ok([v[0], v[1], v[2]]),
        n => Err(PyValueError::new_err(format!(
            "{name} has {n} components: it takes 2 or 3"
        ))),
    }
}

fn command_dict<'py>(py: Python<'py>, c: &Command) -> PyResult<Bound<'py, PyDict>> {
    let d = &c.diagnostics;
    let out = PyDict::new(py);
    out.set_item("input", c.input.to_vec())?;
    out.set_item("sequence", c.sequence)?;
    out.set_item("mode", format!("{:?}", d.mode).to_lowercase())?;
    out.set_item("cbf_phase", format!("{:?}", d.cbf_phase).to_lowercase())?;
    out.set_item("qp_status", format!("{:?}", d.qp_status))?;
    out.set_item("target", d.target.to_vec())?;
    out.set_item("nominal_input", d.nominal_input.to_vec())?;
    out.set_item("barrier", d.barrier)?;
    out.set_item("qp_solved", d.qp_solved != 0)?;
    out.set_item("qp_active", d.qp_active != 0)?;
    out.set_item("degenerate", d.degenerate != 0)?;
    out.set_item("stale_references", d.stale_references != 0)?;
    out.set_item("target_fallback", d.target_fallback != 0)?;
    out.set_item("safety_constraints", d.safety_constraints)?;
    out.set_item("reach_relaxed", d.reach_relaxed != 0)?;
    out.set_item("safety_braked", d.safety_braked != 0)?;
    Ok(out)
}
