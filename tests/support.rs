//! Helpers shared by the integration tests.

use swarm_model::Scenario;

/// Loads a shipped scenario by file name (`paper-case-iii.toml`).
pub fn shipped(name: &str) -> Scenario {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../scenarios")
        .join(name);
    Scenario::from_path(&path).unwrap_or_else(|e| panic!("{e}"))
}
