//! `orchestrator generate`: a bearing-rigid leader-follower swarm of any size, grown by
//! Henneberg vertex additions on a triangular lattice: every new follower is placed next to
//! two already placed agents that are themselves neighbours, so it sees them at 60 degrees
//! (non-parallel) and well within sensing range. The leaders follow an endless circle, so a
//! run can last hours. The same seed gives the same scenario on every machine.

use std::collections::BTreeSet;
use std::fmt::Write as _;
use swarm_model::Scenario;

/// What to generate.
#[derive(Clone, Debug)]
pub struct SwarmSpec {
    pub agents: usize,
    pub leaders: usize,
    pub seed: u64,
    /// Seconds; the plan is endless, so any duration works.
    pub duration: f64,
    pub solver: String,
}

/// Lattice spacing (m): references at 1 m, well inside `R_crit` = 1.75 m.
const SPACING: f64 = 1.0;
/// Largest jitter of a desired position (m), so the formation is not perfectly regular.
const JITTER: f64 = 0.05;
/// Largest initial offset from the desired position (m), per axis.
const OFFSET: f64 = 0.1;

/// SplitMix64: a tiny generator whose output never changes between versions, so a seed
/// names a scenario for good.
pub(crate) struct SplitMix(pub(crate) u64);

impl SplitMix {
    pub(crate) fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [-1, 1).
    fn symmetric(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }

    pub(crate) fn below(&mut self, n: u64) -> u64 {
        self.next() % n
    }
}

type Site = (i32, i32);

fn position((a, b): Site) -> (f64, f64) {
    (
        SPACING * (a as f64 + 0.5 * b as f64),
        SPACING * b as f64 * 0.75f64.sqrt(),
    )
}

const NEIGHBOURS: [Site; 6] = [(1, 0), (0, 1), (-1, 1), (-1, 0), (0, -1), (1, -1)];

fn adjacent((a, b): Site) -> impl Iterator<Item = Site> {
    NEIGHBOURS.iter().map(move |(da, db)| (a + da, b + db))
}

/// Two placed lattice neighbours of `s` that are not opposite each other (so their bearings
/// from `s` are 60 or 120 degrees apart), preferring adjacent ones (60 degrees).
fn reference_pair(s: Site, taken: &BTreeSet<Site>) -> Option<[Site; 2]> {
    let around: Vec<usize> = (0..6).filter(|&k| taken.contains(&step(s, k))).collect();
    let mut best = None;
    for (i, &a) in around.iter().enumerate() {
        for &b in &around[i + 1..] {
            match (b - a).min(6 + a - b) {
                1 => return Some([step(s, a), step(s, b)]),
                2 if best.is_none() => best = Some([step(s, a), step(s, b)]),
                _ => {}
            }
        }
    }
    best
}

fn step((a, b): Site, k: usize) -> Site {
    (a + NEIGHBOURS[k].0, b + NEIGHBOURS[k].1)
}

/// Grows `n` sites: two adjacent seeds, then each new site is attached to two placed,
/// non-opposite neighbours (returned with it). Candidates nearer the centre are preferred (a
/// compact swarm keeps neighbour counts low), with random ties so seeds give different shapes.
fn grow(n: usize, rng: &mut SplitMix) -> Vec<(Site, Option<[Site; 2]>)> {
    let mut placed = vec![((0, 0), None), ((1, 0), None)];
    let mut taken: BTreeSet<Site> = placed.iter().map(|&(s, _)| s).collect();
    // Kept as the swarm grows rather than recomputed from every placed site (which made
    // 4 096 agents take minutes): the open sites next to the swarm, and the sum of the placed
    // positions, added in placement order as the full sum would be.
    let mut frontier: BTreeSet<Site> = BTreeSet::new();
    let mut sum = (0.0, 0.0);
    for &(s, _) in &placed {
        frontier.extend(adjacent(s).filter(|a| !taken.contains(a)));
        let (x, y) = position(s);
        sum = (sum.0 + x, sum.1 + y);
    }
    while placed.len() < n {
        let centre = (sum.0 / placed.len() as f64, sum.1 / placed.len() as f64);
        let mut candidates: Vec<(f64, Site, [Site; 2])> = frontier
            .iter()
            .filter_map(|&s| reference_pair(s, &taken).map(|pair| (s, pair)))
            .map(|(s, pair)| {
                let (x, y) = position(s);
                let d = ((x - centre.0).powi(2) + (y - centre.1).powi(2)).sqrt();
                (d + 0.6 * (rng.symmetric() + 1.0), s, pair)
            })
            .collect();
        candidates.sort_by(|a, b| a.0.total_cmp(&b.0));
        let (_, site, pair) = candidates[0];
        taken.insert(site);
        frontier.remove(&site);
        frontier.extend(adjacent(site).filter(|a| !taken.contains(a)));
        let (x, y) = position(site);
        sum = (sum.0 + x, sum.1 + y);
        placed.push((site, Some(pair)));
    }
    placed
}

/// A swarm that cannot be generated.
#[derive(Debug, thiserror::Error)]
pub enum GenerateError {
    #[error("--agents is {0}: a leader-follower formation needs at least 3 agents")]
    TooFewAgents(usize),
    #[error("--leaders is {leaders}: it must be at least 2 (two leaders fix scale and position) and fewer than --agents ({agents})")]
    Leaders { leaders: usize, agents: usize },
    /// The generator wrote a scenario validation refuses: a bug of the generator.
    #[error("the generated scenario does not validate")]
    Invalid(#[from] swarm_model::ScenarioError),
}

/// The scenario text. It passes the same validation as a hand-written scenario.
pub fn generate(spec: &SwarmSpec) -> Result<String, GenerateError> {
    if spec.agents < 3 {
        return Err(GenerateError::TooFewAgents(spec.agents));
    }
    if spec.leaders < 2 || spec.leaders >= spec.agents {
        return Err(GenerateError::Leaders {
            leaders: spec.leaders,
            agents: spec.agents,
        });
    }
    let mut rng = SplitMix(spec.seed);
    let sites = grow(spec.agents, &mut rng);
    let id_of = |site: Site| sites.iter().position(|&(s, _)| s == site).expect("placed") + 1;
    let extent = sites
        .iter()
        .map(|&(s, _)| {
            let (x, y) = position(s);
            (x * x + y * y).sqrt()
        })
        .fold(0.0, f64::max);
    let radius = (4.0 * extent).max(10.0);
    let mut t = String::new();
    let _ = writeln!(
        t,
        "# Generated by `orchestrator generate --agents {} --leaders {} --seed {}`: a triangular-lattice\n\
         # formation grown by Henneberg vertex additions, leaders on an endless circle.",
        spec.agents, spec.leaders, spec.seed
    );
    let _ = writeln!(t, "name = \"swarm-{}-seed{}\"", spec.agents, spec.seed);
    let _ = writeln!(
        t,
        "description = \"{} agents ({} leaders), mixed dynamics, circle of radius {radius:.1} m at 0.2 m/s.\"\n",
        spec.agents, spec.leaders
    );
    let _ = writeln!(
        t,
        "[simulation]\ndt = 0.001\nduration = {:?}\nrecord_period = 0.01\n\n\
         [sensing]\nlambda = 1.9\ndelta_safe = 0.15\neta = 1.45\nnu_safe_deg = 15.0\nhysteresis = 0.05\n\n\
         [gains]\nkappa1 = 1.5\nkappa2 = 2.5\n\n[reach_cbf]\ntau = 1.0\ngamma_deg = 5.0\n\n\
         [controller]\nrigidity_maintenance = true\nqp_solver = \"{}\"\n\n\
         [input_bounds]\ndouble_integrator = {{ max_accel = 1.5, shape = \"norm\" }}\n\
         differential_drive = {{ max_accel = 1.5, max_turn_rate = 4.0 }}\n\n\
         [plan]\nkind = \"circle\"\nradius = {radius:.1}\nspeed = 0.2\nstart_heading_deg = 0.0\n",
        spec.duration, spec.solver
    );
    for (k, &(site, pair)) in sites.iter().enumerate() {
        let (x, y) = position(site);
        let leader = k < spec.leaders;
        let (jx, jy) = if leader {
            (0.0, 0.0)
        } else {
            (JITTER * rng.symmetric(), JITTER * rng.symmetric())
        };
        let _ = writeln!(
            t,
            "[[agents]]\nid = {}\nrole = \"{}\"\ndesired = [{:.4}, {:.4}]",
            k + 1,
            if leader { "leader" } else { "follower" },
            x + jx,
            y + jy
        );
        if !leader {
            let dynamics = if rng.below(3) == 0 {
                "differential-drive"
            } else {
                "double-integrator"
            };
            let _ = writeln!(
                t,
                "dynamics = \"{dynamics}\"\ninitial_offset = [{:.4}, {:.4}]",
                OFFSET * rng.symmetric(),
                OFFSET * rng.symmetric()
            );
            // The Henneberg pair itself: 1 m away, 60 or 120 degrees apart.
            if let Some([a, b]) = pair {
                let _ = writeln!(t, "references = [{}, {}]", id_of(a), id_of(b));
            }
        }
        t.push('\n');
    }
    Scenario::from_toml(&t, "generated scenario")?;
    Ok(t)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(agents: usize, seed: u64) -> SwarmSpec {
        SwarmSpec {
            agents,
            leaders: 2,
            seed,
            duration: 20.0,
            solver: "projection".into(),
        }
    }

    #[test]
    fn every_follower_is_a_henneberg_vertex_addition() {
        let mut rng = SplitMix(7);
        let sites = grow(40, &mut rng);
        for (k, &(s, pair)) in sites.iter().enumerate().skip(2) {
            let earlier: BTreeSet<Site> = sites[..k].iter().map(|&(s, _)| s).collect();
            let [a, b] = pair.expect("followers have a pair");
            assert!(
                earlier.contains(&a) && earlier.contains(&b),
                "site {k}: references placed before it"
            );
            assert!(
                adjacent(s).any(|t| t == a) && adjacent(s).any(|t| t == b),
                "site {k}: 1 m away"
            );
            let (pa, pb, ps) = (position(a), position(b), position(s));
            let cross = (pa.0 - ps.0) * (pb.1 - ps.1) - (pa.1 - ps.1) * (pb.0 - ps.0);
            assert!(
                cross.abs() > 0.8,
                "site {k}: bearings 60 or 120 degrees apart (sin = {cross})"
            );
        }
        let unique: BTreeSet<Site> = sites.iter().map(|&(s, _)| s).collect();
        assert_eq!(unique.len(), 40);
    }

    #[test]
    fn generated_swarms_validate_and_the_seed_names_them() {
        for n in [3, 8, 17, 64, 128] {
            let text = generate(&spec(n, 1)).unwrap();
            let s = Scenario::from_toml(&text, "t").unwrap();
            assert_eq!(s.agents.len(), n);
            assert!(
                s.agents
                    .iter()
                    .any(|a| a.dynamics == swarm_model::scenario::DynamicsKind::DifferentialDrive)
                    || n < 8
            );
        }
        assert_eq!(
            generate(&spec(20, 5)).unwrap(),
            generate(&spec(20, 5)).unwrap()
        );
        assert_ne!(
            generate(&spec(20, 5)).unwrap(),
            generate(&spec(20, 6)).unwrap()
        );
    }

    #[test]
    fn bad_sizes_are_refused_with_the_rule() {
        let e = generate(&spec(2, 1)).unwrap_err().to_string();
        assert!(e.contains("--agents is 2"), "{e}");
        let mut s = spec(10, 1);
        s.leaders = 10;
        let e = generate(&s).unwrap_err().to_string();
        assert!(e.contains("--leaders is 10"), "{e}");
    }

    #[test]
    fn a_generated_swarm_converges_in_the_simulator() {
        for seed in [1, 2] {
            let text = generate(&spec(24, seed)).unwrap();
            let s = Scenario::from_toml(&text, "t").unwrap();
            let out = crate::sim::simulate(&s, |_| {}).unwrap();
            let sm = &out.summary;
            assert!(
                sm.final_formation_error_mean < 0.02,
                "seed {seed}: {}",
                sm.final_formation_error_mean
            );
            assert!(sm.rigidity_lost_intervals.is_empty(), "seed {seed}");
            assert!(sm.reference_link_breaks.is_empty(), "seed {seed}");
        }
    }
}
