pub mod agents;
pub mod bench;
pub mod generate;
pub mod replay;
pub mod run;
pub mod sim;
pub mod soak;
pub mod validate;

use anyhow::Result;
use std::path::Path;
use swarm_model::scenario::Actuation;
use swarm_model::{Scenario, DEFAULT_SCENARIO, DEFAULT_SCENARIO_ORIGIN};

/// Loads the scenario at `path` with its text, or the embedded default, with its actuation
/// replaced when the command line gives one.
pub fn load_with_text(
    path: Option<&Path>,
    actuation: Option<Actuation>,
) -> Result<(Scenario, String)> {
    let (scenario, text) = load_as_written(path)?;
    let origin = path.map_or(DEFAULT_SCENARIO_ORIGIN.to_string(), |p| {
        p.display().to_string()
    });
    with_actuation(scenario, text, actuation, &origin)
}

/// `scenario` (whose TOML is `text`) with `simulation.actuation` set to `actuation`, in the
/// text too, so the run's copy of the scenario says what ran.
pub fn with_actuation(
    scenario: Scenario,
    text: String,
    actuation: Option<Actuation>,
    origin: &str,
) -> Result<(Scenario, String)> {
    let Some(actuation) = actuation.filter(|&a| a != scenario.simulation.actuation) else {
        return Ok((scenario, text));
    };
    let text = orchestrator::runner::bench::set_fields(
        &text,
        &[(
            "simulation",
            "actuation",
            toml::Value::String(actuation.name().into()),
        )],
    )?;
    Ok((Scenario::from_toml(&text, origin)?, text))
}

fn load_as_written(path: Option<&Path>) -> Result<(Scenario, String)> {
    Ok(match path {
        Some(p) => {
            let scenario = swarm_runtime::files::read_scenario(p)?;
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
        Some(p) => swarm_runtime::files::read_scenario(p)?,
        None => Scenario::from_toml(DEFAULT_SCENARIO, DEFAULT_SCENARIO_ORIGIN)?,
    })
}

/// Prints the margin's line, warns when the measured latency needs more than `delta_safe`, and
/// fails when `require` and the worst latency does.
pub fn margin_verdict(
    report: &orchestrator::contract::report::RunReport,
    require: bool,
) -> Result<()> {
    let Some(margin) = report.runtime.as_ref().and_then(|rt| rt.margin.as_ref()) else {
        return Ok(());
    };
    if let Some(warning) = margin.warning() {
        orchestrator::errln!("warning: {warning}");
    }
    if require && margin.max_exceeded() {
        anyhow::bail!(
            "--require-margin: the worst control-loop latency needs {:.4} m of sensing margin, more than delta_safe = {} m (report.json runtime.margin has each follower)",
            margin.worst()[2],
            margin.delta_safe
        );
    }
    Ok(())
}
