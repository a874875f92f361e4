//! The two targets of a follower, in its own frame, from the relative positions of its
//! references (paper Sec. V-A and V-B), in the plane and in space. Both use direction vectors
//! and cross products, never slopes, so vertical bearings need no special case.

#[allow(unused_imports)]
use swarm_types::float::*;
use swarm_types::geometry::{cross, perp, Vec2, Vec3, Vector};

/// If the base `d` is at least `2 eta`, no isosceles apex with legs `eta` exists; the apex
/// is then built with legs `APEX_FALLBACK_RATIO * d / 2`.
pub const APEX_FALLBACK_RATIO: f64 = 1.05;

/// A target and whether it had to fall back from the paper's definition.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Target<const D: usize> {
    pub position: Vector<D>,
    pub fallback: bool,
}

/// Bearing-guided target `p_T^b`: the intersection of the lines through `r1`, `r2` (relative
/// positions of the references) along the desired bearings `g1`, `g2`. With exact
/// measurements and references in place it equals `p_i^d - p_i`.
/// Parallel desired bearings (rejected at load) fall back to the references' midpoint.
pub fn bearing_guided(r1: Vec2, r2: Vec2, g1: Vec2, g2: Vec2) -> Target<2> {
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
pub fn rigidity_critical(r1: Vec2, r2: Vec2, eta: f64, desired_side: f64) -> Target<2> {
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
    let (height, fallback) = apex_height(eta, d);
    Target {
        position: mid + normal * (side * height),
        fallback,
    }
}

/// The apex's distance from the base's midpoint, and whether it fell back to longer legs.
fn apex_height(eta: f64, d: f64) -> (f64, bool) {
    let (legs, fallback) = if 2.0 * eta > d {
        (eta, false)
    } else {
        (APEX_FALLBACK_RATIO * d / 2.0, true)
    };
    ((legs * legs - d * d / 4.0).sqrt(), fallback)
}

/// [`bearing_guided`] in space: the point nearest to both desired bearing lines (least
/// squares, `(P1 + P2) x = P1 r1 + P2 r2` with `P_k = I - g_k g_k^T`), which is the midpoint of
/// their common perpendicular: the lines are skew while the references are out of place, and
/// meet at the paper's intersection when they are in place. Parallel desired bearings (rejected
/// at load) fall back to the references' midpoint, as in the plane.
pub fn bearing_guided_in_space(r1: Vec3, r2: Vec3, g1: Vec3, g2: Vec3) -> Target<3> {
    let b = g1.dot(&g2);
    let det = 1.0 - b * b;
    if g1.cross(&g2).norm() < 1e-12 {
        return Target {
            position: (r1 + r2) / 2.0,
            fallback: true,
        };
    }
    // Line k is r_k + s_k g_k; the common perpendicular's feet solve the 2x2 normal equations.
    let w = r1 - r2;
    let (d1, d2) = (g1.dot(&w), g2.dot(&w));
    let s1 = (b * d2 - d1) / det;
    let s2 = (d2 - b * d1) / det;
    Target {
        position: ((r1 + g1 * s1) + (r2 + g2 * s2)) / 2.0,
        fallback: false,
    }
}

/// [`rigidity_critical`] in space. The apexes at `eta` from both references form a circle
/// about the base's axis; the one chosen lies along the agent's own offset from that axis, so
/// the target moves continuously with the agent and the agent never has to cross the axis (in
/// a plane this is the agent's side of the base, the planar rule). On the axis itself, along
/// `desired_side` (`-(g^d_ij1 + g^d_ij2)`, towards the desired position) made orthogonal to the
/// base, and failing that any direction orthogonal to it.
pub fn rigidity_critical_in_space(r1: Vec3, r2: Vec3, eta: f64, desired_side: Vec3) -> Target<3> {
    let base = r2 - r1;
    let d = base.norm();
    let mid = (r1 + r2) / 2.0;
    if d < 1e-12 {
        return Target {
            position: mid + Vec3::new(0.0, eta, 0.0),
            fallback: true,
        };
    }
    let axis = base / d;
    let across = |w: Vec3| w - axis * axis.dot(&w);
    let offset = across(-mid);
    let hint = across(desired_side);
    let normal = if offset.norm() > 1e-12 {
        offset.normalize()
    } else if hint.norm() > 1e-12 {
        hint.normalize()
    } else {
        // Any direction orthogonal to the base: the one nearest the vertical, else nearest y.
        let up = across(Vec3::z());
        if up.norm() > 1e-6 {
            up.normalize()
        } else {
            across(Vec3::y()).normalize()
        }
    };
    let (height, fallback) = apex_height(eta, d);
    Target {
        position: mid + normal * height,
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

    fn v3(x: f64, y: f64, z: f64) -> Vec3 {
        Vec3::new(x, y, z)
    }

    fn unit3() -> impl Strategy<Value = Vec3> {
        (-1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0)
            .prop_map(|(x, y, z)| v3(x, y, z))
            .prop_filter("a direction", |g| g.norm() > 0.1)
            .prop_map(|g| g.normalize())
    }

    fn point3() -> impl Strategy<Value = Vec3> {
        (-3.0f64..3.0, -3.0f64..3.0, -3.0f64..3.0).prop_map(|(x, y, z)| v3(x, y, z))
    }

    fn lift(p: Vec2) -> Vec3 {
        v3(p.x, p.y, 0.0)
    }

    proptest! {
        /// In space too, references in place put the target at the desired position.
        #[test]
        fn in_space_the_bearing_target_is_the_offset_to_the_desired_position(
            pid in point3(), j1 in point3(), j2 in point3(), p in point3(),
        ) {
            let (g1, g2) = (bearing(&(j1 - pid)), bearing(&(j2 - pid)));
            prop_assume!(g1.is_some() && g2.is_some());
            let (g1, g2) = (g1.unwrap(), g2.unwrap());
            prop_assume!(g1.cross(&g2).norm() > 0.05);
            let t = bearing_guided_in_space(j1 - p, j2 - p, g1, g2);
            prop_assert!(!t.fallback);
            prop_assert!((t.position - (pid - p)).norm() < 1e-9 * (1.0 + (pid - p).norm()));
        }

        /// Skew lines: the target is the least-squares point, where the gradient of the summed
        /// squared distances to both lines vanishes.
        #[test]
        fn in_space_the_bearing_target_is_nearest_to_both_lines(
            r1 in point3(), r2 in point3(), g1 in unit3(), g2 in unit3(),
        ) {
            prop_assume!(g1.cross(&g2).norm() > 0.05);
            let x = bearing_guided_in_space(r1, r2, g1, g2).position;
            let across = |g: Vec3, w: Vec3| w - g * g.dot(&w);
            let gradient = across(g1, x - r1) + across(g2, x - r2);
            prop_assert!(gradient.norm() < 1e-9 * (1.0 + x.norm()));
        }

        /// A planar configuration gives the planar targets (to round-off).
        #[test]
        fn in_a_plane_the_targets_in_space_are_the_planar_ones(
            r1 in (-3.0f64..3.0, -3.0f64..3.0), r2 in (-3.0f64..3.0, -3.0f64..3.0),
            a1 in 0.0f64..std::f64::consts::TAU, a2 in 0.0f64..std::f64::consts::TAU,
        ) {
            let (r1, r2) = (v(r1.0, r1.1), v(r2.0, r2.1));
            let (g1, g2) = (v(a1.cos(), a1.sin()), v(a2.cos(), a2.sin()));
            prop_assume!(cross(&g1, &g2).abs() > 0.05);
            let plane = bearing_guided(r1, r2, g1, g2).position;
            let space = bearing_guided_in_space(lift(r1), lift(r2), lift(g1), lift(g2)).position;
            prop_assert!((space - lift(plane)).norm() < 1e-9 * (1.0 + plane.norm()));
            let side = cross(&g1, &g2).signum();
            prop_assume!(cross(&(r2 - r1), &(-r1)).abs() > 1e-6 && (r2 - r1).norm() > 1e-3);
            let plane = rigidity_critical(r1, r2, 1.45, side).position;
            let space = rigidity_critical_in_space(lift(r1), lift(r2), 1.45, -(lift(g1) + lift(g2)));
            prop_assert!((space.position - lift(plane)).norm() < 1e-9);
        }

        /// The apex in space is at eta from both references, on the agent's side of the axis
        /// (the agent, the axis and the apex in one half-plane).
        #[test]
        fn in_space_the_apex_is_eta_from_both_on_the_agents_side(
            r1 in point3(), axis in unit3(), d in 0.1f64..2.5, hint in unit3(),
        ) {
            let eta = 1.45;
            let r2 = r1 + axis * d;
            let across = |w: Vec3| w - axis * axis.dot(&w);
            prop_assume!(across(-(r1 + r2) / 2.0).norm() > 1e-3);
            let t = rigidity_critical_in_space(r1, r2, eta, hint);
            prop_assert!(!t.fallback);
            prop_assert!(((t.position - r1).norm() - eta).abs() < 1e-9);
            prop_assert!(((t.position - r2).norm() - eta).abs() < 1e-9);
            let towards_agent = across(-(r1 + r2) / 2.0).normalize();
            let towards_apex = across(t.position - (r1 + r2) / 2.0).normalize();
            prop_assert!((towards_agent - towards_apex).norm() < 1e-9);
        }
    }

    #[test]
    fn on_the_axis_the_apex_in_space_turns_to_the_desired_side() {
        // The agent (the origin) on the base between references at (+-1, 0, 0): the desired
        // side, up, decides.
        let t = rigidity_critical_in_space(v3(-1.0, 0.0, 0.0), v3(1.0, 0.0, 0.0), 1.45, Vec3::z());
        assert!(!t.fallback);
        assert!(t.position.x.abs() < 1e-15 && t.position.y.abs() < 1e-15 && t.position.z > 0.0);
        // A desired side along the base itself: the direction nearest the vertical.
        let t = rigidity_critical_in_space(v3(-1.0, 0.0, 0.0), v3(1.0, 0.0, 0.0), 1.45, Vec3::x());
        assert!(t.position.z > 0.0);
        // A vertical base: nearest y.
        let t = rigidity_critical_in_space(v3(0.0, 0.0, -1.0), v3(0.0, 0.0, 1.0), 1.45, Vec3::z());
        assert!(t.position.y > 0.0);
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
