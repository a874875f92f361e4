pub mod agents;
pub mod bench;
pub mod generate;
pub mod link_keys;
pub mod replay;
pub mod run;
pub mod sim;
pub mod soak;
pub mod sweep;
pub mod validate;

use anyhow::Result;
use orchestrator::runner::limits::Limits;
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

/// Warns when the measured latency needs more sensing margin than `delta_safe`.
pub fn margin_warning(report: &orchestrator::contract::report::RunReport) {
    let margin = report.runtime.as_ref().and_then(|rt| rt.margin.as_ref());
    if let Some(warning) = margin.and_then(|m| m.warning()) {
        orchestrator::errln!("warning: {warning}");
    }
}

/// The limits the command line sets, each checked for a value it can hold.
pub fn limits(
    args: &crate::cli::LimitArgs,
    require_margin: bool,
    max_rss_growth_pct: Option<f64>,
) -> Result<Limits> {
    if let Some(ms) = args.max_rejoin_ms {
        if !(ms.is_finite() && ms > 0.0) {
            anyhow::bail!("--max-rejoin-ms is {ms}: it must be a positive number of milliseconds");
        }
    }
    if let Some(p) = max_rss_growth_pct {
        if !(p.is_finite() && p >= 0.0) {
            anyhow::bail!("--max-rss-growth-pct is {p}: it must be a percentage of at least 0");
        }
    }
    let coasted = args.max_coasted_pct;
    if !(coasted.is_finite() && (0.0..=100.0).contains(&coasted)) {
        anyhow::bail!("--max-coasted-pct is {coasted}: it must be a percentage from 0 to 100");
    }
    Ok(Limits {
        max_coasted_pct: coasted,
        max_deadline_misses: args.max_deadline_misses,
        max_runtime_misses: args.max_runtime_misses,
        max_rejoin_ms: args.max_rejoin_ms,
        max_rss_growth_pct,
        require_rigid: args.require_rigid,
        require_safe: args.require_safe,
        require_margin,
    })
}

/// `--require-safe` needs the radius that defines a violation.
pub fn require_safety_table(require_safe: bool, scenario: &swarm_model::Scenario) -> Result<()> {
    if require_safe && scenario.safety.is_none() {
        anyhow::bail!(
            "--require-safe: scenario {} has no [safety] table, so no radius defines a violation",
            scenario.name
        );
    }
    Ok(())
}

/// The line that tells where a live view listens (on `port`, the one bound for port 0).
pub fn live_line(options: &swarm_live::LiveOptions, port: u16) -> String {
    let address = std::net::SocketAddr::new(options.address.ip(), port);
    format!(
        "live view: ws://{address} (Foxglove: Open connection), {} frames/s",
        options.rate_hz
    )
}
