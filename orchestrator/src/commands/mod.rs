pub mod bench;
pub mod generate;
pub mod replay;
pub mod run;
pub mod sim;
pub mod soak;
pub mod validate;

use anyhow::Result;
use std::path::Path;
use swarm_model::{Scenario, DEFAULT_SCENARIO, DEFAULT_SCENARIO_ORIGIN};

/// Loads the scenario at `path` with its text, or the embedded default.
pub fn load_with_text(path: Option<&Path>) -> Result<(Scenario, String)> {
    Ok(match path {
        Some(p) => {
            let scenario = Scenario::from_path(p)?;
            let text = std::fs::read_to_string(p)?;
            (scenario, text)
        }
        None => (
            Scenario::from_toml(DEFAULT_SCENARIO, DEFAULT_SCENARIO_ORIGIN)?,
            DEFAULT_SCENARIO.to_string(),
        ),
    })
}

/// Loads the scenario at `path`, or the embedded default.
pub fn load(path: Option<&Path>) -> Result<Scenario> {
    Ok(match path {
        Some(p) => Scenario::from_path(p)?,
        None => Scenario::from_toml(DEFAULT_SCENARIO, DEFAULT_SCENARIO_ORIGIN)?,
    })
}
