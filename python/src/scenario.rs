//! `Scenario`: a scenario's TOML, loaded from a path, a TOML string or a dict, edited by dotted
//! field, checked with the CLI's rules (its errors raised as `ScenarioError` in its words),
//! saved.

use crate::convert::{from_python, table_from_python, table_to_python};
use crate::{message, ScenarioError};
use pyo3::exceptions::{PyOSError, PyTypeError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyString};
use std::path::PathBuf;
use swarm_model::{DEFAULT_SCENARIO, DEFAULT_SCENARIO_ORIGIN};

/// A scenario (the TOML of `orchestrator sim`). `Scenario()` is the paper's case (iii);
/// `Scenario(x)` takes a path, a TOML string or a dict.
#[pyclass(module = "swarm_formation")]
#[derive(Clone, Debug)]
pub struct Scenario {
    table: toml::Table,
    origin: String,
}

impl Scenario {
    fn from_text(text: &str, origin: &str) -> PyResult<Scenario> {
        let table: toml::Table = text.parse().map_err(|e: toml::de::Error| {
            ScenarioError::new_err(format!(
                "scenario {origin} does not parse: {}",
                e.message().trim_end()
            ))
        })?;
        Ok(Scenario {
            table,
            origin: origin.to_string(),
        })
    }

    /// `source` as a scenario: a `Scenario`, a dict, a path or TOML text (a string with a line
    /// break or an `=` is text).
    pub fn coerce(source: &Bound<'_, PyAny>) -> PyResult<Scenario> {
        if let Ok(s) = source.cast::<Scenario>() {
            return Ok(s.borrow().clone());
        }
        if let Ok(dict) = source.cast::<PyDict>() {
            return Ok(Scenario {
                table: table_from_python(dict, "")?,
                origin: "<dict>".into(),
            });
        }
        if let Ok(text) = source.cast::<PyString>() {
            let text = text.to_str()?;
            if text.contains('\n') || text.contains('=') {
                return Scenario::from_text(text, "<string>");
            }
            return Scenario::read(PathBuf::from(text));
        }
        if let Ok(path) = source.extract::<PathBuf>() {
            return Scenario::read(path);
        }
        Err(PyTypeError::new_err(
            "a scenario is a Scenario, a path, a TOML string or a dict",
        ))
    }

    fn read(path: PathBuf) -> PyResult<Scenario> {
        let text = std::fs::read_to_string(&path)
            .map_err(|e| PyOSError::new_err(format!("cannot read {}: {e}", path.display())))?;
        Scenario::from_text(&text, &path.display().to_string())
    }

    pub fn text(&self) -> PyResult<String> {
        toml::to_string(&self.table).map_err(|e| ScenarioError::new_err(e.to_string()))
    }

    /// The scenario resolved by the model's rules, or `ScenarioError` with every violation.
    pub fn resolved(&self) -> PyResult<swarm_model::Scenario> {
        swarm_model::Scenario::from_toml(&self.text()?, &self.origin)
            .map_err(|e| ScenarioError::new_err(message(&e)))
    }
}

#[pymethods]
impl Scenario {
    #[new]
    #[pyo3(signature = (source = None))]
    fn new(source: Option<&Bound<'_, PyAny>>) -> PyResult<Scenario> {
        match source {
            Some(s) => Scenario::coerce(s),
            None => Scenario::from_text(DEFAULT_SCENARIO, DEFAULT_SCENARIO_ORIGIN),
        }
    }

    /// The scenario in the file at `path`.
    #[staticmethod]
    fn load(path: PathBuf) -> PyResult<Scenario> {
        Scenario::read(path)
    }

    /// The scenario written as TOML in `text`.
    #[staticmethod]
    fn from_toml(text: &str) -> PyResult<Scenario> {
        Scenario::from_text(text, "<string>")
    }

    /// The scenario of a dict in the TOML's shape.
    #[staticmethod]
    fn from_dict(table: &Bound<'_, PyDict>) -> PyResult<Scenario> {
        Ok(Scenario {
            table: table_from_python(table, "")?,
            origin: "<dict>".into(),
        })
    }

    /// Raises `ScenarioError` (the CLI's message: every violation, field, value and rule) unless
    /// the scenario keeps every rule.
    fn validate(&self) -> PyResult<()> {
        self.resolved().map(|_| ())
    }

    /// Sets the dotted `field` (`"sensing.eta"`, `"agents.3.initial_position"`) to `value`; a
    /// float field given a whole number stays a float. Not checked until `validate` or
    /// `simulate`, so related fields can be changed one after another.
    fn set(&mut self, field: &str, value: &Bound<'_, PyAny>) -> PyResult<()> {
        let value = from_python(value, field)?;
        orchestrator::sweep::edit::set_field(&mut self.table, field, &value)
            .map_err(|e| ScenarioError::new_err(e.to_string()))
    }

    /// The value at the dotted `field`.
    fn get<'py>(&self, py: Python<'py>, field: &str) -> PyResult<Bound<'py, PyAny>> {
        let missing =
            || pyo3::exceptions::PyKeyError::new_err(format!("the scenario has no {field}"));
        let mut parts = field.split('.');
        let first = parts.next().unwrap_or_default();
        let mut at = self.table.get(first).ok_or_else(missing)?;
        for part in parts {
            at = match at {
                toml::Value::Table(t) => t.get(part),
                toml::Value::Array(a) => part.parse::<usize>().ok().and_then(|k| a.get(k)),
                _ => None,
            }
            .ok_or_else(missing)?;
        }
        crate::convert::to_python(py, at)
    }

    fn to_toml(&self) -> PyResult<String> {
        self.text()
    }

    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        table_to_python(py, &self.table)
    }

    /// Writes the scenario's TOML to `path`.
    fn save(&self, path: PathBuf) -> PyResult<()> {
        std::fs::write(&path, self.text()?)
            .map_err(|e| PyOSError::new_err(format!("cannot write {}: {e}", path.display())))
    }

    #[getter]
    fn name(&self) -> PyResult<String> {
        Ok(self.resolved()?.name)
    }

    /// The agents' ids, in the scenario's order (the order of every array `simulate` returns).
    #[getter]
    fn agent_ids(&self) -> PyResult<Vec<u32>> {
        Ok(self.resolved()?.agents.iter().map(|a| a.id).collect())
    }

    /// 2 or 3.
    #[getter]
    fn dimension(&self) -> PyResult<usize> {
        Ok(self.resolved()?.dimension.components())
    }

    fn __repr__(&self) -> String {
        format!("Scenario({})", self.origin)
    }
}
