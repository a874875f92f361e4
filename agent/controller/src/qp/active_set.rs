//! The nearest point of a polyhedron `{y : n_k . y >= h_k}` to a target, by the dual active-set
//! method of Goldfarb and Idnani (Math. Programming 27, 1983) with the identity Hessian: start at
//! the target (the unconstrained minimum), take the most violated half-space, and step along
//! its normal projected off the active ones until it holds (then it joins them) or an active
//! multiplier would turn negative (then that one leaves). Every step keeps the active
//! half-spaces tight and their multipliers non-negative, and the objective only grows, so the
//! method ends after finitely many steps at the exact minimiser, or proves the polyhedron
//! empty (a violated half-space whose normal the active ones span with multipliers that cannot
//! turn negative).
//!
//! At most [`MAX_VARS`] variables and [`MAX_HALF_SPACES`] half-spaces, in fixed arrays: no heap,
//! so the embedded controller runs it too.

// Matrices of at most 4 x 4, indexed as the formulas are written.
#![allow(clippy::needless_range_loop)]

#[allow(unused_imports)]
use swarm_types::float::*;

/// Variables at most: an input in space and one slack.
pub const MAX_VARS: usize = 4;
/// Half-spaces at most: the safety barriers', the reach-CBF's, the slack's sign and a box's six
/// faces.
pub const MAX_HALF_SPACES: usize = 48;

/// A violation below this (the half-spaces are unit normals, so it is a distance in the
/// problem's coordinates, relative to the offset's size) counts as satisfied: round-off.
const VIOLATION_TOL: f64 = 1e-12;
/// A normal whose part off the active normals has a squared length below this (of its own 1) is
/// spanned by them.
const SPANNED_TOL: f64 = 1e-20;
/// Steps at most; each adds or drops a half-space, and the method needs a few per active one.
const MAX_STEPS: usize = 8 * MAX_HALF_SPACES;

pub type Point = [f64; MAX_VARS];

/// The half-spaces `n_k . y >= h_k` in `vars` variables, each stored with a unit normal.
#[derive(Clone, Copy, Debug)]
pub struct Polyhedron {
    normals: [Point; MAX_HALF_SPACES],
    offsets: [f64; MAX_HALF_SPACES],
    len: usize,
    vars: usize,
    /// A half-space with a zero normal and a positive offset was given: nothing satisfies it.
    empty: bool,
    /// More half-spaces were given than it holds.
    overflowed: bool,
}

/// How the search ended.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Nearest {
    /// The minimiser.
    Found(Point),
    /// No point satisfies every half-space.
    Empty,
    /// The step limit was reached (or the polyhedron overflowed): the last point, which may
    /// violate some half-space.
    Unfinished(Point),
}

impl Polyhedron {
    /// No half-space yet, in `vars` (at most [`MAX_VARS`]) variables.
    pub fn new(vars: usize) -> Polyhedron {
        Polyhedron {
            normals: [[0.0; MAX_VARS]; MAX_HALF_SPACES],
            offsets: [0.0; MAX_HALF_SPACES],
            len: 0,
            vars: vars.min(MAX_VARS),
            empty: false,
            overflowed: false,
        }
    }

    /// Adds `normal . y >= offset`. A zero normal holds everywhere (offset at most 0) or nowhere.
    pub fn push(&mut self, normal: Point, offset: f64) {
        let length = dot(&normal, &normal, self.vars).sqrt();
        if length == 0.0 || !length.is_finite() || !offset.is_finite() {
            // Non-finite data satisfies nothing: no point is safe to return.
            self.empty |= offset > 0.0 || !length.is_finite() || !offset.is_finite();
            return;
        }
        if self.len == MAX_HALF_SPACES {
            self.overflowed = true;
            return;
        }
        let mut unit = [0.0; MAX_VARS];
        for (u, n) in unit.iter_mut().zip(&normal).take(self.vars) {
            *u = n / length;
        }
        self.normals[self.len] = unit;
        self.offsets[self.len] = offset / length;
        self.len += 1;
    }

    /// `n_k . y - h_k`: how far `y` is inside half-space `k` (negative outside).
    fn margin(&self, k: usize, y: &Point) -> f64 {
        dot(&self.normals[k], y, self.vars) - self.offsets[k]
    }

    /// The most violated half-space at `y`, beyond round-off.
    fn most_violated(&self, y: &Point) -> Option<usize> {
        let mut worst = None;
        let mut most = 0.0;
        for k in 0..self.len {
            let violation = -self.margin(k, y) - VIOLATION_TOL * (1.0 + self.offsets[k].abs());
            if violation > most {
                most = violation;
                worst = Some(k);
            }
        }
        worst
    }

    /// The point nearest `target` that satisfies every half-space.
    pub fn nearest(&self, target: &Point) -> Nearest {
        if self.empty {
            return Nearest::Empty;
        }
        let mut active = Active::default();
        let mut y = *target;
        for _ in 0..MAX_STEPS {
            let Some(p) = self.most_violated(&y) else {
                return if self.overflowed {
                    Nearest::Unfinished(y)
                } else {
                    Nearest::Found(y)
                };
            };
            match self.enforce(p, &mut y, &mut active) {
                Some(()) => {}
                None => return Nearest::Empty,
            }
        }
        Nearest::Unfinished(y)
    }

    /// Steps until half-space `p` holds with equality and joins the active set (`None`: no point
    /// satisfies it together with the active ones).
    fn enforce(&self, p: usize, y: &mut Point, active: &mut Active) -> Option<()> {
        let n = self.vars;
        let mut multiplier = 0.0;
        // Each pass either ends or drops an active half-space: at most `MAX_VARS + 1` passes.
        for _ in 0..=MAX_VARS {
            let (r, d) = active.split(self, &self.normals[p]);
            let dd = dot(&d, &d, n);
            let margin = self.margin(p, y);
            // The full step makes `p` tight; along `d` the active ones stay tight.
            let full = if dd > SPANNED_TOL {
                -margin / dd
            } else {
                f64::INFINITY
            };
            // The partial step turns the first active multiplier to zero.
            let (partial, leaving) = active.first_to_vanish(&r);
            let step = full.min(partial);
            if !step.is_finite() {
                return None;
            }
            if full.is_finite() {
                for (yk, dk) in y.iter_mut().zip(&d).take(n) {
                    *yk += step * dk;
                }
            }
            active.shift(&r, step);
            multiplier += step;
            if full <= partial {
                active.push(p, multiplier);
                return Some(());
            }
            active.remove(leaving);
        }
        // Unreachable in exact arithmetic; a round-off loop is left to the caller's step limit.
        Some(())
    }
}

/// The active half-spaces and their multipliers.
#[derive(Clone, Copy, Debug, Default)]
struct Active {
    index: [usize; MAX_VARS],
    multiplier: [f64; MAX_VARS],
    len: usize,
}

impl Active {
    fn push(&mut self, k: usize, multiplier: f64) {
        if self.len < MAX_VARS {
            self.index[self.len] = k;
            self.multiplier[self.len] = multiplier;
            self.len += 1;
        }
    }

    fn remove(&mut self, at: usize) {
        for j in at + 1..self.len {
            self.index[j - 1] = self.index[j];
            self.multiplier[j - 1] = self.multiplier[j];
        }
        self.len -= 1;
    }

    /// `normal = N^T r + d` with `d` orthogonal to the active normals `N`: `r` solves the Gram
    /// system `N N^T r = N normal` (Cholesky, at most 4 x 4).
    fn split(&self, poly: &Polyhedron, normal: &Point) -> (Point, Point) {
        let (n, m) = (poly.vars, self.len);
        let row = |j: usize| &poly.normals[self.index[j]];
        let mut gram = [[0.0; MAX_VARS]; MAX_VARS];
        let mut r = [0.0; MAX_VARS];
        for i in 0..m {
            for j in 0..=i {
                gram[i][j] = dot(row(i), row(j), n);
            }
            r[i] = dot(row(i), normal, n);
        }
        cholesky_solve(&mut gram, &mut r, m);
        let mut d = *normal;
        for (j, &rj) in r.iter().enumerate().take(m) {
            for (dk, nk) in d.iter_mut().zip(row(j)).take(n) {
                *dk -= rj * nk;
            }
        }
        (r, d)
    }

    /// The step at which the first multiplier with `r_j > 0` reaches zero, and which it is.
    fn first_to_vanish(&self, r: &Point) -> (f64, usize) {
        let mut best = (f64::INFINITY, 0);
        for j in 0..self.len {
            if r[j] > 0.0 {
                let t = self.multiplier[j] / r[j];
                if t < best.0 {
                    best = (t, j);
                }
            }
        }
        best
    }

    fn shift(&mut self, r: &Point, step: f64) {
        for j in 0..self.len {
            self.multiplier[j] = (self.multiplier[j] - step * r[j]).max(0.0);
        }
    }
}

fn dot(a: &Point, b: &Point, n: usize) -> f64 {
    a.iter().zip(b).take(n).map(|(x, y)| x * y).sum()
}

/// Solves `G x = b` in place (`b` becomes `x`) for the symmetric positive definite `m x m` `G`
/// given by its lower triangle. The active normals are independent (a spanned one never
/// joins), so `G` is positive definite; a pivot lost to round-off leaves that component 0.
fn cholesky_solve(g: &mut [[f64; MAX_VARS]; MAX_VARS], b: &mut Point, m: usize) {
    for j in 0..m {
        let mut diagonal = g[j][j];
        for k in 0..j {
            diagonal -= g[j][k] * g[j][k];
        }
        let pivot = if diagonal > 0.0 { diagonal.sqrt() } else { 0.0 };
        g[j][j] = pivot;
        for i in j + 1..m {
            let mut v = g[i][j];
            for k in 0..j {
                v -= g[i][k] * g[j][k];
            }
            g[i][j] = if pivot > 0.0 { v / pivot } else { 0.0 };
        }
    }
    for i in 0..m {
        let mut v = b[i];
        for k in 0..i {
            v -= g[i][k] * b[k];
        }
        b[i] = if g[i][i] > 0.0 { v / g[i][i] } else { 0.0 };
    }
    for i in (0..m).rev() {
        let mut v = b[i];
        for k in i + 1..m {
            v -= g[k][i] * b[k];
        }
        b[i] = if g[i][i] > 0.0 { v / g[i][i] } else { 0.0 };
    }
}
