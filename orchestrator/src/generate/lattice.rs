//! Where a generated swarm's agents sit: Henneberg growth on a lattice whose neighbours are all
//! at one spacing, the triangular lattice in the plane and the face-centred cubic one (stacked
//! triangular layers) in space. Every new follower is placed next to two already placed agents,
//! its references, whose bearings from it are not parallel.

use super::SplitMix;
use std::collections::BTreeSet;
use swarm_model::Dimension;

/// A lattice site: coordinates along the lattice's basis (`c = 0` in the plane).
pub type Site = (i32, i32, i32);

/// Spacing in the plane (m): references at 1 m, well inside `R_crit` = 1.75 m; every site
/// senses 12 others within lambda = 1.9 m.
const PLANE_SPACING: f64 = 1.0;
/// Spacing in space (m): at 1 m a site of the bulk would sense 42 others (shells at 1, 1.41 and
/// 1.73 m), more than a measurement holds; at 1.2 m, 18 (1.2 and 1.70 m).
const SPACE_SPACING: f64 = 1.2;
/// In space, the height of the leaders' layer (m) above the ground.
pub const FLIGHT_HEIGHT: f64 = 3.0;
/// In space, the layers a swarm may use: the leaders' and one above and below it. Aerial swarms
/// fly in altitude bands; and a slab keeps the rigidity monitor's sparse factorization as cheap
/// as a planar one (a ball of 10 000 agents fills its factor like a 3-D mesh, which costs
/// minutes per simulated second).
const LAYERS: std::ops::RangeInclusive<i32> = -1..=1;

/// The six neighbours in the plane, in turning order (adjacent entries 60 degrees apart), then
/// the six of the layers above and below in space.
const NEIGHBOURS: [Site; 12] = [
    (1, 0, 0),
    (0, 1, 0),
    (-1, 1, 0),
    (-1, 0, 0),
    (0, -1, 0),
    (1, -1, 0),
    (0, 0, 1),
    (-1, 0, 1),
    (0, -1, 1),
    (0, 0, -1),
    (1, 0, -1),
    (0, 1, -1),
];

/// The lattice of a dimension.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Lattice(pub Dimension);

impl Lattice {
    fn neighbours(self) -> &'static [Site] {
        match self.0 {
            Dimension::Plane => &NEIGHBOURS[..6],
            Dimension::Space => &NEIGHBOURS,
        }
    }

    /// The site's position (m), `z` at the lattice's own height (0 for the seed layer).
    pub fn position(self, (a, b, c): Site) -> [f64; 3] {
        match self.0 {
            Dimension::Plane => [
                PLANE_SPACING * (a as f64 + 0.5 * b as f64),
                PLANE_SPACING * b as f64 * 0.75f64.sqrt(),
                0.0,
            ],
            Dimension::Space => {
                let (a, b, c) = (a as f64, b as f64, c as f64);
                [
                    SPACE_SPACING * (a + 0.5 * b + 0.5 * c),
                    SPACE_SPACING * (b * 0.75f64.sqrt() + c * 3f64.sqrt() / 6.0),
                    SPACE_SPACING * c * (2.0f64 / 3.0).sqrt(),
                ]
            }
        }
    }

    fn step(self, (a, b, c): Site, k: usize) -> Site {
        let (da, db, dc) = self.neighbours()[k];
        (a + da, b + db, c + dc)
    }

    pub fn adjacent(self, s: Site) -> impl Iterator<Item = Site> {
        (0..self.neighbours().len()).map(move |k| self.step(s, k))
    }

    /// Two placed neighbours of `s` that are not opposite each other, the closest pair first
    /// (60 degrees apart, then 90, then 120).
    fn reference_pair(self, s: Site, taken: &BTreeSet<Site>) -> Option<[Site; 2]> {
        let around: Vec<usize> = (0..self.neighbours().len())
            .filter(|&k| taken.contains(&self.step(s, k)))
            .collect();
        if self.0 == Dimension::Plane {
            return planar_pair(s, &around, self);
        }
        let mut best: Option<(f64, [Site; 2])> = None;
        for (i, &a) in around.iter().enumerate() {
            for &b in &around[i + 1..] {
                let (pa, pb) = (
                    self.position(self.step(s, a)),
                    self.position(self.step(s, b)),
                );
                let apart: f64 = (0..3).map(|k| (pa[k] - pb[k]).powi(2)).sum();
                // Squared distance between the two, in spacings: 1, 2, 3 for 60, 90, 120
                // degrees, 4 for opposite (parallel bearings).
                let rank = (apart / (SPACE_SPACING * SPACE_SPACING)).round();
                if rank < 3.5 && best.is_none_or(|(r, _)| rank < r) {
                    best = Some((rank, [self.step(s, a), self.step(s, b)]));
                }
            }
        }
        best.map(|(_, pair)| pair)
    }

    /// Grows `n` sites: two adjacent seeds, then each new site is attached to two placed,
    /// non-opposite neighbours (returned with it). Candidates nearer the centre are preferred (a
    /// compact swarm keeps neighbour counts low; in space, within [`LAYERS`], heights counting
    /// four times), with random ties so seeds give different shapes.
    pub fn grow(self, n: usize, rng: &mut SplitMix) -> Vec<(Site, Option<[Site; 2]>)> {
        let mut placed = vec![((0, 0, 0), None), ((1, 0, 0), None)];
        let mut taken: BTreeSet<Site> = placed.iter().map(|&(s, _)| s).collect();
        // Kept as the swarm grows rather than recomputed from every placed site (which made
        // 4 096 agents take minutes): the open sites next to the swarm, and the sum of the
        // placed positions, added in placement order as the full sum would be.
        let mut frontier: BTreeSet<Site> = BTreeSet::new();
        let mut sum = [0.0; 3];
        let add = |sum: &mut [f64; 3], p: [f64; 3]| (0..3).for_each(|k| sum[k] += p[k]);
        for &(s, _) in &placed {
            frontier.extend(self.adjacent(s).filter(|a| !taken.contains(a)));
            add(&mut sum, self.position(s));
        }
        while placed.len() < n {
            let centre = sum.map(|x| x / placed.len() as f64);
            let mut candidates: Vec<(f64, Site, [Site; 2])> = frontier
                .iter()
                .filter(|&&(_, _, c)| LAYERS.contains(&c))
                .filter_map(|&s| self.reference_pair(s, &taken).map(|pair| (s, pair)))
                .map(|(s, pair)| {
                    let d = self.distance_to_centre(self.position(s), centre);
                    (d + 0.6 * (rng.symmetric() + 1.0), s, pair)
                })
                .collect();
            candidates.sort_by(|a, b| a.0.total_cmp(&b.0));
            let (_, site, pair) = candidates[0];
            taken.insert(site);
            frontier.remove(&site);
            frontier.extend(self.adjacent(site).filter(|a| !taken.contains(a)));
            add(&mut sum, self.position(site));
            placed.push((site, Some(pair)));
        }
        placed
    }

    fn distance_to_centre(self, p: [f64; 3], centre: [f64; 3]) -> f64 {
        let (dx, dy, dz) = (p[0] - centre[0], p[1] - centre[1], 4.0 * (p[2] - centre[2]));
        match self.0 {
            Dimension::Plane => (dx.powi(2) + dy.powi(2)).sqrt(),
            Dimension::Space => (dx.powi(2) + dy.powi(2) + dz.powi(2)).sqrt(),
        }
    }
}

/// In the plane: two placed neighbours adjacent in turning order (60 degrees) if any, else the
/// first two 120 degrees apart.
fn planar_pair(s: Site, around: &[usize], lattice: Lattice) -> Option<[Site; 2]> {
    let mut best = None;
    for (i, &a) in around.iter().enumerate() {
        for &b in &around[i + 1..] {
            match (b - a).min(6 + a - b) {
                1 => return Some([lattice.step(s, a), lattice.step(s, b)]),
                2 if best.is_none() => best = Some([lattice.step(s, a), lattice.step(s, b)]),
                _ => {}
            }
        }
    }
    best
}
