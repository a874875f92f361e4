//! `orchestrator validate`: every rule checked, the reference assignment shown.

use anyhow::Result;
use orchestrator::outln;
use std::path::Path;
use std::process::ExitCode;

pub fn run(path: &Path) -> Result<ExitCode> {
    let scenario = super::load(Some(path))?;
    outln!(
        "{} is valid: {} agents, {} steps of {} s",
        path.display(),
        scenario.agents.len(),
        scenario.steps(),
        scenario.simulation.dt
    );
    for a in &scenario.agents {
        match a.references {
            Some(r) => outln!(
                "  agent {:>3} follower  level {}  references {} and {}{}",
                a.id,
                r.level,
                r.ids[0],
                r.ids[1],
                if r.pinned { " (pinned)" } else { "" }
            ),
            None => outln!("  agent {:>3} leader", a.id),
        }
    }
    Ok(ExitCode::SUCCESS)
}
