//! Swarm-level measures of one instant, from true positions: formation error and bearing error
//! (the rigidity of the sensed graph is `swarm_model::rigidity`).

use swarm_model::geometry::{bearing, Vec3};
use swarm_model::scenario::Scenario;
use swarm_model::SensingRange;

/// The fixed facts the measures compare against.
#[derive(Clone, Debug)]
pub struct FormationGeometry {
    desired: Vec<Vec3>,
    followers: Vec<usize>,
    range: SensingRange,
}

impl FormationGeometry {
    pub fn new(scenario: &Scenario) -> Self {
        FormationGeometry {
            desired: scenario.desired_positions(),
            followers: scenario.follower_indices(),
            range: SensingRange::new(scenario.sensing.lambda),
        }
    }

    pub fn range(&self) -> SensingRange {
        self.range
    }

    pub fn followers(&self) -> &[usize] {
        &self.followers
    }

    /// Mean and largest `||p_i - p_i^d(t)||` over followers, with the plan's `offset` at `t`.
    pub fn formation_error(&self, positions: &[Vec3], offset: Vec3) -> (f64, f64) {
        let errors = self
            .followers
            .iter()
            .map(|&i| (positions[i] - self.desired[i] - offset).norm());
        let (sum, max) = errors.fold((0.0, 0.0f64), |(s, m), e| (s + e, m.max(e)));
        (sum / self.followers.len().max(1) as f64, max)
    }

    /// Mean `||g_ij - g^d_ij||` over the sensed edges (0 with no edge).
    pub fn bearing_error(&self, positions: &[Vec3], edges: &[(usize, usize)]) -> f64 {
        let mut sum = 0.0;
        for &(i, j) in edges {
            let g = bearing(&(positions[j] - positions[i]));
            let gd = bearing(&(self.desired[j] - self.desired[i]));
            if let (Some(g), Some(gd)) = (g, gd) {
                sum += (g - gd).norm();
            }
        }
        sum / edges.len().max(1) as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const CASE_III: &str = include_str!("../../../scenarios/paper-case-iii.toml");

    #[test]
    fn desired_formation_has_zero_errors_and_is_rigid() {
        let s = Scenario::from_toml(CASE_III, "t").unwrap();
        let g = FormationGeometry::new(&s);
        let offset = Vec3::new(1.3, -0.4, 0.0);
        let pos: Vec<Vec3> = s.desired_positions().iter().map(|p| p + offset).collect();
        let edges = g.range().edges(&pos);
        let (mean, max) = g.formation_error(&pos, offset);
        assert!(mean < 1e-15 && max < 1e-15);
        assert!(g.bearing_error(&pos, &edges) < 1e-15);
        let mut monitor =
            swarm_model::rigidity::RigidityMonitor::new(pos.len(), g.followers(), s.dimension);
        let r = monitor.evaluate(&pos, &edges);
        assert!(!r.lost);
        assert!(r.log10_det > -3.0 && r.min_eigenvalue > 1e-3, "{r:?}");
    }

    #[test]
    fn scaled_formation_keeps_bearings_but_not_positions() {
        let s = Scenario::from_toml(CASE_III, "t").unwrap();
        let g = FormationGeometry::new(&s);
        let pos: Vec<Vec3> = s.desired_positions().iter().map(|p| p * 1.1).collect();
        let edges = g.range().edges(&s.desired_positions());
        assert!(g.bearing_error(&pos, &edges) < 1e-15);
        assert!(g.formation_error(&pos, Vec3::zeros()).0 > 0.05);
    }
}
