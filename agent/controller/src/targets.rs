//! The two targets of a follower, in its own frame, from the relative positions of its
//! references (paper Sec. V-A and V-B). Both use direction vectors and 2-D cross products,
//! never slopes, so vertical bearings need no special case.

#[allow(unused_imports)]
use swarm_types::float::*;
use swarm_types::geometry::{cross, perp, Vec2};

/// If the base `d` is at least `2 eta`, no isosceles apex with legs `eta` exists; the apex
/// is then built with legs `APEX_FALLBACK_RATIO * d / 2`.
pub const APEX_FALLBACK_RATIO: f64 = 1.05;

/// A target and whether it had to fall back from the paper's definition.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Target {
    pub position: Vec2,
    pub fallback: bool,
}

/// Bearing-guided target `p_T^b`: the intersection of the lines through `r1`, `r2` (relative
/// positions of the references) along the desired bearings `g1`, `g2`. With exact
/// measurements and references in place it equals `p_i^d - p_i`.
/// Parallel desired bearings (rejected at load) fall back to the references' midpoint.
pub fn bearing_guided(r1: Vec2, r2: Vec2, g1: Vec2, g2: Vec2) -> Target {
    let det = cross(&g1, &g2);
    if det.abs() < 1e-12 {
        return Target {
            position: (r1 + r2) / 2.0,
            fallback: true,
        };
    }
    // Rows: cross(g_k, x) = cross(g_k, r_k), i.e. x lies on line k.
    let c1 = cross(&g1, &r1);
    let c2 = cross(&g2, &r2);
    Target {
        position: Vec2::new(c1 * g2.x - g1.x * c2, c1 * g2.y - g1.y * c2) / det,
        fallback: false,
    }
}

/// Rigidity-critical target `p_T^r`: the apex of the isosceles triangle with legs `eta` on
/// the base `r1`-`r2`, on the same side of the base as the agent (the origin), so the agent
/// never has to cross the collinear line. On the line itself, `desired_side` (the sign of
/// `g^d_ij1 x g^d_ij2`, the side of the desired position) decides.
pub fn rigidity_critical(r1: Vec2, r2: Vec2, eta: f64, desired_side: f64) -> Target {
    let base = r2 - r1;
    let d = base.norm();
    let mid = (r1 + r2) / 2.0;
    if d < 1e-12 {
        // Coincident references: any point at distance eta keeps both links.
        return Target {
            position: mid + Vec2::new(0.0, eta),
            fallback: true,
        };
    }
    let normal = perp(&base) / d;
    let agent_side = normal.dot(&-mid);
    let side = if agent_side.abs() > 1e-12 {
        agent_side.signum()
    } else if desired_side != 0.0 {
        desired_side.signum()
    } else {
        1.0
    };
    let (legs, fallback) = if 2.0 * eta > d {
        (eta, false)
    } else {
        (APEX_FALLBACK_RATIO * d / 2.0, true)
    };
    let height = (legs * legs - d * d / 4.0).sqrt();
    Target {
        position: mid + normal * (side * height),
        fallback,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use swarm_types::geometry::bearing;

    fn v(x: f64, y: f64) -> Vec2 {
        Vec2::new(x, y)
    }

    proptest! {
        /// With the references at their desired positions, the bearing-guided target is the
        /// agent's offset to its own desired position, wherever the agent is.
        #[test]
        fn bearing_target_is_the_offset_to_the_desired_position(
            pid in (-3.0f64..3.0, -3.0f64..3.0),
            j1 in (-3.0f64..3.0, -3.0f64..3.0),
            j2 in (-3.0f64..3.0, -3.0f64..3.0),
            agent in (-3.0f64..3.0, -3.0f64..3.0),
        ) {
            let (pid, j1, j2, p) = (v(pid.0, pid.1), v(j1.0, j1.1), v(j2.0, j2.1), v(agent.0, agent.1));
            let g1 = bearing(&(j1 - pid));
            let g2 = bearing(&(j2 - pid));
            prop_assume!(g1.is_some() && g2.is_some());
            let (g1, g2) = (g1.unwrap(), g2.unwrap());
            prop_assume!(cross(&g1, &g2).abs() > 0.05);
            let t = bearing_guided(j1 - p, j2 - p, g1, g2);
            prop_assert!(!t.fallback);
            prop_assert!((t.position - (pid - p)).norm() < 1e-9 * (1.0 + (pid - p).norm()));
        }

        #[test]
        fn apex_is_eta_from_both_references_on_the_agents_side(
            j1 in (-3.0f64..3.0, -3.0f64..3.0),
            angle in 0.0f64..std::f64::consts::TAU,
            d in 0.1f64..2.5,
            side_point in (-3.0f64..3.0, -3.0f64..3.0),
        ) {
            let eta = 1.45;
            let j1 = v(j1.0, j1.1);
            let j2 = j1 + v(angle.cos(), angle.sin()) * d;
            let agent = v(side_point.0, side_point.1);
            let (r1, r2) = (j1 - agent, j2 - agent);
            let side = cross(&(r2 - r1), &(-r1));
            prop_assume!(side.abs() > 1e-6);
            let t = rigidity_critical(r1, r2, eta, 1.0);
            prop_assert!(!t.fallback);
            prop_assert!(((t.position - r1).norm() - eta).abs() < 1e-9);
            prop_assert!(((t.position - r2).norm() - eta).abs() < 1e-9);
            let apex_side = cross(&(r2 - r1), &(t.position - r1));
            prop_assert!(apex_side * side > 0.0, "apex on the other side");
        }
    }

    #[test]
    fn vertical_bearings_need_no_slope() {
        // Desired: agent at origin, j1 straight above, j2 to the right.
        let t = bearing_guided(v(0.0, 2.0), v(1.0, 0.0), v(0.0, 1.0), v(1.0, 0.0));
        assert!(t.position.norm() < 1e-15);
        // The agent moved by (0.3, -0.2): its target points back.
        let t = bearing_guided(v(-0.3, 2.2), v(0.7, 0.2), v(0.0, 1.0), v(1.0, 0.0));
        assert!((t.position - v(-0.3, 0.2)).norm() < 1e-15);
    }

    #[test]
    fn apex_falls_back_when_the_base_is_too_long_and_uses_desired_side_on_the_line() {
        let t = rigidity_critical(v(-2.0, 1.0), v(2.0, 1.0), 1.45, 1.0);
        assert!(t.fallback);
        assert!(((t.position - v(-2.0, 1.0)).norm() - 2.0 * APEX_FALLBACK_RATIO).abs() < 1e-12);
        // Agent on the base line: the desired side picks the half-plane.
        let up = rigidity_critical(v(-1.0, 0.0), v(1.0, 0.0), 1.45, 1.0);
        let down = rigidity_critical(v(-1.0, 0.0), v(1.0, 0.0), 1.45, -1.0);
        assert!(up.position.y > 0.0 && down.position.y < 0.0);
    }
}
