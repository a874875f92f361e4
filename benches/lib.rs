//! Scenarios for the benchmarks.

use swarm_model::Scenario;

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
