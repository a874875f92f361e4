//! Leader-rooted reference assignment (paper Lemma 2 and the Selection Rule), computed once
//! from the desired formation's sensing graph `G(0)`.

use crate::geometry::{bearing, horizontal, Vec3};
use crate::sensing::SensingRange;

/// Two bearings whose cross product is below this are parallel: they cannot locate a point.
pub const PARALLEL_SIN: f64 = 1e-6;

/// One follower's references and level.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Assignment {
    /// Agent indices of the two references, `j1` then `j2`.
    pub references: [usize; 2],
    /// `1 + max(level(j1), level(j2))`; leaders have level 0.
    pub level: u32,
    /// `|g^d_ij1 x g^d_ij2|`: the sine of the angle the references subtend at `p_i^d`.
    pub sin_angle: f64,
}

/// Why the assignment failed for one follower.
#[derive(Clone, Debug, PartialEq)]
pub enum AssignmentError {
    /// No two non-parallel lower-level neighbours in `G(0)` (Assumption 1 fails there).
    NoReferencePair { follower: usize },
    /// A pinned pair is parallel, out of range, or waits on a cycle of pinned followers.
    PinnedPairUnusable {
        follower: usize,
        reason: &'static str,
    },
}

/// Input of [`assign`]: the desired formation and what the scenario says about each agent.
pub struct AssignmentInput<'a> {
    pub desired: &'a [Vec3],
    pub is_leader: &'a [bool],
    /// Agents that steer in the horizontal plane within a formation in space (ground robots):
    /// their pairs are judged by the bearings' horizontal directions.
    pub horizontal: &'a [bool],
    /// Pinned reference pairs (agent indices), if the scenario gives them.
    pub pinned: &'a [Option<[usize; 2]>],
    pub range: SensingRange,
    /// Pairs subtending at least this sine are preferred among pairs of equal levels.
    pub preferred_sin: f64,
}

/// Assigns every follower two references of lower level, in rounds: leaders have level 0, and
/// in each round every unassigned follower that senses two non-parallel agents assigned in an
/// earlier round picks the pair of lowest levels (ties: a pair subtending at least
/// `preferred_sin`, then the widest angle, then the lowest indices).
pub fn assign(input: &AssignmentInput) -> Result<Vec<Option<Assignment>>, Vec<AssignmentError>> {
    let n = input.desired.len();
    let mut level: Vec<Option<u32>> = (0..n).map(|i| input.is_leader[i].then_some(0)).collect();
    let mut out: Vec<Option<Assignment>> = vec![None; n];
    loop {
        let known = level.clone();
        let mut progress = false;
        for i in (0..n).filter(|&i| known[i].is_none()) {
            let found = match input.pinned[i] {
                Some(pair) => pinned_pair(input, &known, i, pair),
                None => best_pair(input, &known, i),
            };
            if let Some(a) = found {
                level[i] = Some(a.level);
                out[i] = Some(a);
                progress = true;
            }
        }
        if !progress {
            break;
        }
    }
    let errors: Vec<AssignmentError> = (0..n)
        .filter(|&i| level[i].is_none())
        .map(|i| match input.pinned[i] {
            Some(pair) => AssignmentError::PinnedPairUnusable {
                follower: i,
                reason: pinned_defect(input, i, pair).unwrap_or(
                    "the references never get a level: they depend on this follower through a cycle",
                ),
            },
            None => AssignmentError::NoReferencePair { follower: i },
        })
        .collect();
    if errors.is_empty() {
        Ok(out)
    } else {
        Err(errors)
    }
}

fn sin_between(input: &AssignmentInput, i: usize, j: usize, k: usize) -> Option<f64> {
    let along = |j: usize| {
        let offset = input.desired[j] - input.desired[i];
        if input.horizontal[i] {
            horizontal(&offset)
        } else {
            offset
        }
    };
    let gj = bearing(&along(j))?;
    let gk = bearing(&along(k))?;
    Some(crate::geometry::sin_between(&gj, &gk))
}

fn in_range(input: &AssignmentInput, i: usize, j: usize) -> bool {
    i != j && input.range.senses(input.desired[i], input.desired[j])
}

fn best_pair(input: &AssignmentInput, known: &[Option<u32>], i: usize) -> Option<Assignment> {
    let candidates: Vec<(usize, u32)> = (0..input.desired.len())
        .filter_map(|j| known[j].map(|l| (j, l)))
        .filter(|&(j, _)| in_range(input, i, j))
        .collect();
    let mut best: Option<(Assignment, (u32, u32, bool, f64))> = None;
    for (a, &(j, lj)) in candidates.iter().enumerate() {
        for &(k, lk) in &candidates[a + 1..] {
            let Some(sin) = sin_between(input, i, j, k) else {
                continue;
            };
            if sin <= PARALLEL_SIN {
                continue;
            }
            let key = (lj.max(lk), lj.min(lk), sin < input.preferred_sin, -sin);
            let better = match &best {
                None => true,
                Some((_, bk)) => key.partial_cmp(bk) == Some(std::cmp::Ordering::Less),
            };
            if better {
                let assignment = Assignment {
                    references: [j, k],
                    level: 1 + lj.max(lk),
                    sin_angle: sin,
                };
                best = Some((assignment, key));
            }
        }
    }
    best.map(|(a, _)| a)
}

fn pinned_pair(
    input: &AssignmentInput,
    known: &[Option<u32>],
    i: usize,
    pair: [usize; 2],
) -> Option<Assignment> {
    let (lj, lk) = (known[pair[0]]?, known[pair[1]]?);
    if pinned_defect(input, i, pair).is_some() {
        return None;
    }
    Some(Assignment {
        references: pair,
        level: 1 + lj.max(lk),
        sin_angle: sin_between(input, i, pair[0], pair[1])?,
    })
}

/// Why a pinned pair cannot serve whatever the levels, if it cannot.
fn pinned_defect(input: &AssignmentInput, i: usize, pair: [usize; 2]) -> Option<&'static str> {
    if pair[0] == pair[1] || pair.contains(&i) {
        return Some("the two references must be distinct agents other than the follower");
    }
    if !in_range(input, i, pair[0]) || !in_range(input, i, pair[1]) {
        return Some("a reference is out of sensing range in the desired formation");
    }
    match sin_between(input, i, pair[0], pair[1]) {
        Some(s) if s > PARALLEL_SIN => None,
        _ => Some("the desired bearings to the two references are parallel"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p2(x: f64, y: f64) -> Vec3 {
        Vec3::new(x, y, 0.0)
    }

    /// The paper's case-study formation (agents 1..8 at indices 0..7).
    fn paper() -> (Vec<Vec3>, Vec<bool>) {
        let d = [
            (-0.30, 0.00),
            (0.30, 0.00),
            (-0.55, 0.80),
            (0.55, 0.80),
            (-0.55, -0.80),
            (0.55, -0.80),
            (0.00, 2.30),
            (0.00, -2.30),
        ];
        let pos = d.iter().map(|&(x, y)| p2(x, y)).collect();
        let leaders = (0..8).map(|i| i < 2).collect();
        (pos, leaders)
    }

    fn run(
        pos: &[Vec3],
        leaders: &[bool],
        pinned: &[Option<[usize; 2]>],
    ) -> Result<Vec<Option<Assignment>>, Vec<AssignmentError>> {
        assign(&AssignmentInput {
            desired: pos,
            is_leader: leaders,
            horizontal: &vec![false; pos.len()],
            pinned,
            range: SensingRange::new(1.9),
            preferred_sin: 15f64.to_radians().sin(),
        })
    }

    #[test]
    fn finds_the_papers_reference_pairs_and_levels() {
        let (pos, leaders) = paper();
        let a = run(&pos, &leaders, &[None; 8]).unwrap();
        assert!(a[0].is_none() && a[1].is_none());
        for f in &a[2..6] {
            assert_eq!(f.unwrap().references, [0, 1]);
            assert_eq!(f.unwrap().level, 1);
        }
        assert_eq!(a[6].unwrap().references, [2, 3]);
        assert_eq!(a[7].unwrap().references, [4, 5]);
        assert_eq!(a[6].unwrap().level, 2);
    }

    #[test]
    fn rejects_a_follower_that_sees_only_one_assigned_agent() {
        let (mut pos, leaders) = paper();
        pos[6] = p2(-0.55, 2.6); // agent 7 now senses only agent 3
        let err = run(&pos, &leaders, &[None; 8]).unwrap_err();
        assert_eq!(err, vec![AssignmentError::NoReferencePair { follower: 6 }]);
    }

    #[test]
    fn rejects_collinear_references() {
        let pos = vec![p2(0.0, 0.0), p2(1.0, 0.0), p2(2.0, 0.0)];
        let err = run(&pos, &[true, true, false], &[None; 3]).unwrap_err();
        assert_eq!(err, vec![AssignmentError::NoReferencePair { follower: 2 }]);
    }

    #[test]
    fn rejects_a_single_leader() {
        let (pos, mut leaders) = paper();
        leaders[1] = false;
        assert!(run(&pos, &leaders, &[None; 8]).is_err());
    }

    #[test]
    fn honours_pinned_pairs_and_rejects_cycles() {
        let (pos, leaders) = paper();
        let mut pinned = [None; 8];
        pinned[3] = Some([0, 2]); // agent 4 on agents 1 and 3
        let a = run(&pos, &leaders, &pinned).unwrap();
        assert_eq!(a[3].unwrap().references, [0, 2]);
        assert_eq!(a[3].unwrap().level, 2);
        assert_eq!(a[6].unwrap().level, 3);
        pinned[2] = Some([0, 3]); // agent 3 on agents 1 and 4: a cycle 3 <-> 4
        let err = run(&pos, &leaders, &pinned).unwrap_err();
        assert_eq!(err.len(), 3, "{err:?}"); // 3 and 4 pinned in a cycle, 7 has no assigned pair
        assert!(
            matches!(err[0], AssignmentError::PinnedPairUnusable { follower: 2, reason } if reason.contains("cycle"))
        );
    }
}
