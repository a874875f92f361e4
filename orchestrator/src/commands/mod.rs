pub mod sim;
pub mod validate;

use anyhow::Result;
use std::path::Path;
use swarm_model::{Scenario, DEFAULT_SCENARIO, DEFAULT_SCENARIO_ORIGIN};

/// Loads the scenario at `path`, or the embedded default.
pub fn load(path: Option<&Path>) -> Result<Scenario> {
    Ok(match path {
        Some(p) => Scenario::from_path(p)?,
        None => Scenario::from_toml(DEFAULT_SCENARIO, DEFAULT_SCENARIO_ORIGIN)?,
    })
}
