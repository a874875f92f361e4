//! Swarms made to measure, for benchmarks and scaling runs.

/// A triangular-lattice formation of `n` agents (rows of 8, spacing 1 m), two leaders at the
/// bottom left, every third follower a differential-drive robot, small deterministic initial
/// offsets; the paper's parameters, `duration` seconds at 1 ms, moving at 0.2 m/s.
/// Each lattice point senses at most 12 others within lambda = 1.9 m.
pub fn lattice_toml(n: usize, duration: f64, solver: &str) -> String {
    let mut text = format!(
        "name = \"lattice-{n}\"\n[simulation]\ndt = 0.001\nduration = {duration}\n\
         [sensing]\nlambda = 1.9\ndelta_safe = 0.15\neta = 1.45\nnu_safe_deg = 15.0\nhysteresis = 0.05\n\
         [gains]\nkappa1 = 1.5\nkappa2 = 2.5\n[reach_cbf]\ntau = 1.0\ngamma_deg = 5.0\n\
         [controller]\nqp_solver = \"{solver}\"\n[plan]\nkind = \"constant-velocity\"\nvelocity = [0.2, 0.0]\n"
    );
    for k in 0..n {
        let (row, col) = (k / 8, k % 8);
        let x = col as f64 + if row % 2 == 1 { 0.5 } else { 0.0 };
        let y = row as f64 * 0.75f64.sqrt();
        let leader = k < 2;
        // Deterministic offsets in [-0.05, 0.05].
        let jitter = |s: usize| ((k * 7919 + s * 104_729) % 101) as f64 / 1000.0 - 0.05;
        text.push_str(&format!(
            "[[agents]]\nid = {}\nrole = \"{}\"\ndesired = [{x}, {y}]\n",
            k + 1,
            if leader { "leader" } else { "follower" }
        ));
        if !leader {
            let dynamics = if k % 3 == 0 {
                "differential-drive"
            } else {
                "double-integrator"
            };
            text.push_str(&format!(
                "dynamics = \"{dynamics}\"\ninitial_offset = [{}, {}]\n",
                jitter(1),
                jitter(2)
            ));
        }
    }
    text
}
