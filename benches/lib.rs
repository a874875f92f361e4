//! Scenarios for the benchmarks.

use swarm_model::Scenario;

/// `orchestrator generate --agents <agents> --seed 1` in the plane (projection solver, 10 s),
/// loaded.
pub fn generated(agents: usize) -> Scenario {
    let text = orchestrator::generate::generate(&orchestrator::generate::SwarmSpec {
        agents,
        leaders: 2,
        seed: 1,
        duration: 10.0,
        solver: "projection".into(),
        dimension: swarm_model::Dimension::Plane,
        safety: false,
        obstacles: 0,
    })
    .expect("generate a swarm");
    Scenario::from_toml(&text, "generated").expect("a valid swarm")
}

/// The lattice of [`orchestrator::swarms::lattice_toml`], loaded.
pub fn lattice(n: usize, duration: f64, solver: &str) -> Scenario {
    let text = orchestrator::swarms::lattice_toml(n, duration, solver);
    Scenario::from_toml(&text, "lattice").unwrap_or_else(|e| panic!("{e}"))
}

#[cfg(test)]
mod tests {
    #[test]
    fn lattice_is_valid_and_converges() {
        let s = super::lattice(16, 20.0, "projection");
        let out = orchestrator::sim::simulate(&s, |_| {}).unwrap();
        assert!(
            out.summary.final_formation_error_mean < 0.02,
            "{:?}",
            out.summary.final_formation_error_mean
        );
        assert!(out.summary.rigidity_lost_intervals.is_empty());
        assert!(out.summary.reference_link_breaks.is_empty());
    }
}
