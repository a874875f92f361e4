//! Collision avoidance: every sensed neighbour and obstacle gives a half-space on the robot's own
//! acceleration. A static obstacle's is the barrier below with the obstacle's nearest point for
//! `p_j`, at rest, the robot braking alone and taking all of it; a neighbour's is its share of
//! the pairwise barrier of Wang, Ames and Egerstedt (Safety barrier certificates for collisions
//! in multirobot systems, IEEE T-RO 2017) for double integrators that can each brake at
//! `alpha`:
//!
//! `h = sqrt(4 alpha (|dp| - 2 r)) + dp . dv / |dp|`, with `dp = p_i - p_j`, `dv = v_i - v_j`,
//!
//! the relative speed of approach that braking at `2 alpha` still stops before contact.
//! `dh/dt >= -gamma h^3` is linear in the relative acceleration, `-dp . (a_i - a_j) <= b`; robot
//! `i` takes half, `dp . a_i >= -b / 2`, and `j` the other half from its own measurement of the
//! same pair (the measurement is symmetric), so the pair's constraint holds when both hold
//! theirs. A robot already inside `2 r` is asked to move apart at `alpha`. The half-spaces are
//! hard in the QP ([`crate::qp::safe`]); when no input in the limit meets them all (several
//! neighbours and obstacles at once), the robot takes the input that falls least short of
//! them: the largest shortfall as small as the limit allows, nearest braking at `alpha`.
//!
//! Barriers alone deadlock robots that meet head on: each stops the other on the line between
//! them. So a robot closing on a neighbour within its braking horizon keeps right: its nominal
//! input gains `alpha / 2` to the right of the line to that neighbour (in space, the right
//! in the horizontal plane). Both robots of a pair turn to their own right and pass; the
//! barriers, which do not change, still decide what is safe.
//!
//! The half-spaces are on the robot's acceleration `v' = h(v) q`; through the input map they
//! become `(h^T n) . q >= b` on its input `q` (a differential drive's `(a, omega)`), and the
//! braking and the nudge are mapped back by `h^-1`.

use crate::cbf::HalfSpace;
use crate::qp::safe::{SafeProblem, SafeQp, SafeSolution, MAX_SAFETY};
use nalgebra::SMatrix;
#[allow(unused_imports)]
use swarm_types::float::*;
use swarm_types::geometry::from_wire;
use swarm_types::messages::{Measurement, QpStatus};
use swarm_types::parameters::SafetySpec;
use swarm_types::{InputLimit, Vector};

/// A robot's collision-avoidance filter.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SafetyFilter {
    spec: SafetySpec,
    /// The far tests for the limit the filter was made for, on the identity input map.
    far: Option<(f64, FarTests)>,
}

/// What the filter made of an input.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Filtered<const D: usize> {
    pub input: Vector<D>,
    pub status: QpStatus,
    /// Half-spaces from neighbours in the QP (those the limit does not already satisfy).
    pub constraints: usize,
    /// How much of the reach-CBF half-space was given up.
    pub relaxation: f64,
    /// No input in the limit met the half-spaces: the robot took the input that falls least
    /// short of them, nearest braking (counted as braking).
    pub braked: bool,
    /// No barrier binds within the limit and no neighbour is to be passed: the robot's own QP
    /// (the paper's, without the filter) decides, and `input` is only `nominal` in the limit.
    pub unconstrained: bool,
}

impl SafetyFilter {
    /// The filter of a robot whose inputs all have norm at most `largest_input`
    /// ([`InputLimit::largest_norm`]; `None` without a limit).
    pub fn new(spec: SafetySpec, largest_input: Option<f64>) -> SafetyFilter {
        SafetyFilter {
            spec,
            far: largest_input.and_then(|l| Some((l, FarTests::new(&spec, l)?))),
        }
    }

    /// The far tests for `limit` through the input map `map`: cached for the identity map,
    /// else through the bound `|map^T n| <= |map|_F |n|`.
    fn far_tests<const D: usize>(
        &self,
        map: &SMatrix<f64, D, D>,
        limit: Option<InputLimit<D>>,
    ) -> Option<FarTests> {
        let largest = limit?.largest_norm();
        let identity = *map == SMatrix::<f64, D, D>::identity();
        match self.far {
            Some((cached, tests)) if identity && cached == largest => Some(tests),
            _ if identity => FarTests::new(&self.spec, largest),
            _ => FarTests::new(&self.spec, largest * map.norm()),
        }
    }

    /// Robot `i`'s share of the barrier with a neighbour at `relative_position = p_j - p_i`
    /// moving at `relative_velocity = v_j - v_i`: half of the pair's, both braking.
    pub fn pair_half_space<const D: usize>(
        &self,
        relative_position: Vector<D>,
        relative_velocity: Vector<D>,
    ) -> HalfSpace<D> {
        let alpha = self.spec.braking_accel;
        let contact = 2.0 * self.spec.agent_radius + self.spec.margin();
        barrier(
            -relative_position,
            -relative_velocity,
            contact,
            Bend::Point,
            2.0 * alpha,
            0.5,
            self.spec.gamma,
        )
    }

    /// The robot's barrier with a static obstacle whose nearest point is at `relative_position`
    /// (`c - p_i`), the robot moving at `velocity`: all of it, only the robot brakes.
    pub fn obstacle_half_space<const D: usize>(
        &self,
        relative_position: Vector<D>,
        velocity: Vector<D>,
    ) -> HalfSpace<D> {
        let alpha = self.spec.braking_accel;
        barrier(
            -relative_position,
            velocity,
            self.spec.agent_radius + self.spec.margin(),
            Bend::Flat,
            alpha,
            1.0,
            self.spec.gamma,
        )
    }

    /// The QP of one tick on the input `q` (acceleration `map q`): `nominal`, the reach
    /// half-space (if due), and every sensed obstacle's and then neighbour's half-space that
    /// `limit` does not already satisfy (obstacles first: the robot alone answers for those),
    /// as many as the problem holds.
    pub fn problem<const D: usize>(
        &self,
        m: &Measurement,
        map: &SMatrix<f64, D, D>,
        nominal: Vector<D>,
        reach: Option<HalfSpace<D>>,
        limit: Option<InputLimit<D>>,
    ) -> SafeProblem<D> {
        let far = self.far_tests(map, limit);
        self.problem_with(m, map, nominal, (reach, limit), far)
    }

    /// [`SafetyFilter::problem`], passing over what `far` says the limit meets (`None`: each
    /// half-space tested in full).
    fn problem_with<const D: usize>(
        &self,
        m: &Measurement,
        map: &SMatrix<f64, D, D>,
        nominal: Vector<D>,
        (reach, limit): (Option<HalfSpace<D>>, Option<InputLimit<D>>),
        far: Option<FarTests>,
    ) -> SafeProblem<D> {
        let mut p = SafeProblem::new(nominal, limit);
        p.reach = reach;
        p.relaxation_weight = self.spec.relaxation_weight;
        let add = |p: &mut SafeProblem<D>, h: HalfSpace<D>| {
            let h = HalfSpace {
                normal: map.transpose() * h.normal,
                offset: h.offset,
            };
            // The limit's least value of `normal . q` already meets it: it cannot bind.
            let implied = limit.is_some_and(|l| {
                let lowest = l.support(-h.normal, nominal);
                h.normal.dot(&lowest) >= h.offset
            });
            if !implied {
                p.push_safety(h);
            }
        };
        let velocity = from_wire::<D>(&m.own_velocity);
        let obstacles = (m.obstacle_count as usize).min(m.obstacles.len());
        let speed_squared = velocity.norm_squared();
        for o in &m.obstacles[..obstacles] {
            let towards = from_wire::<D>(o);
            if far.is_some_and(|f| f.obstacle.implied(towards.norm_squared(), speed_squared)) {
                continue;
            }
            add(&mut p, self.obstacle_half_space::<D>(towards, velocity));
        }
        let count = (m.neighbour_count as usize).min(m.neighbours.len());
        for n in &m.neighbours[..count] {
            if p.safety_len == MAX_SAFETY {
                break;
            }
            let (towards, relative) = (
                from_wire::<D>(&n.relative_position),
                from_wire::<D>(&n.relative_velocity),
            );
            if far.is_some_and(|f| {
                f.pair
                    .implied(towards.norm_squared(), relative.norm_squared())
            }) {
                continue;
            }
            add(&mut p, self.pair_half_space::<D>(towards, relative));
        }
        p
    }

    /// `nominal` made safe by `solver`: the QP's minimiser, or the input that falls least short
    /// of the barriers when no input in the limit meets them; `unconstrained` when none binds.
    /// `map` is the input map `h(v)` (the identity for a double integrator or a quadrotor) and
    /// `map_inverse` its inverse.
    #[allow(clippy::too_many_arguments)]
    pub fn filter<const D: usize>(
        &self,
        solver: &mut SafeQp<D>,
        m: &Measurement,
        (map, map_inverse): (&SMatrix<f64, D, D>, &SMatrix<f64, D, D>),
        nominal: Vector<D>,
        reach: Option<HalfSpace<D>>,
        limit: Option<InputLimit<D>>,
    ) -> Filtered<D> {
        let nudge = self.keep_right::<D>(m);
        let nominal = nominal + map_inverse * nudge;
        let mut p = self.problem(m, map, nominal, reach, limit);
        if nudge != Vector::<D>::zeros() {
            // Passing a neighbour comes first: the reach half-space gives way at the slack's
            // quadratic cost alone, or it would steer back onto the line the nudge leaves.
            p.relaxation_weight = 0.0;
        }
        if p.safety_len == 0 && nudge == Vector::<D>::zeros() {
            // No barrier binds: the robot's own QP, as without the filter.
            return Filtered {
                input: limit.map_or(nominal, |l| l.clamp(nominal)),
                status: QpStatus::NotRun,
                constraints: 0,
                relaxation: 0.0,
                braked: false,
                unconstrained: true,
            };
        }
        let SafeSolution {
            input,
            relaxation,
            status,
        } = solver.solve(&p);
        let solved = status == QpStatus::Optimal && input.iter().all(|x| x.is_finite());
        let input = if solved {
            input
        } else {
            self.fallback(solver, &p, from_wire::<D>(&m.own_velocity), map_inverse)
        };
        Filtered {
            input,
            status,
            constraints: p.safety_len,
            relaxation: if solved { relaxation } else { 0.0 },
            braked: !solved,
            unconstrained: false,
        }
    }

    /// The nudge past the neighbour or obstacle closing fastest within its braking horizon
    /// (the gap within the contact distance plus the distance braking at `alpha` needs at
    /// the closing speed), zero when none is: to the right of a neighbour (both robots of a pair
    /// turn the same way), and past an obstacle on the side the robot already moves to (it
    /// does not move out of the way; straight at it, to the right).
    pub fn keep_right<const D: usize>(&self, m: &Measurement) -> Vector<D> {
        let alpha = self.spec.braking_accel;
        let inverse_alpha = 1.0 / alpha;
        let r = self.spec.agent_radius;
        let own: Vector<D> = from_wire(&m.own_velocity);
        let count = (m.neighbour_count as usize).min(m.neighbours.len());
        let obstacles = (m.obstacle_count as usize).min(m.obstacles.len());
        // (towards it, its velocity relative to the robot, the contact distance, a robot).
        let neighbours = m.neighbours[..count].iter().map(|n| {
            let relative: Vector<D> = from_wire(&n.relative_velocity);
            (
                from_wire::<D>(&n.relative_position),
                relative,
                2.0 * r,
                true,
            )
        });
        let walls = m.obstacles[..obstacles]
            .iter()
            .map(|o| (from_wire::<D>(o), -own, r, false));
        let mut most: Option<(f64, Vector<D>, bool)> = None;
        for (towards, relative, contact, robot) in neighbours.chain(walls) {
            // Closing at most at `|relative|`: beyond `2 contact + |relative|^2 / alpha` it is
            // outside the horizon, told without a square root (with round-off in hand).
            let reach = (2.0 * contact + relative.norm_squared() * inverse_alpha) * (1.0 + 1e-9);
            if towards.norm_squared() >= reach * reach {
                continue;
            }
            let distance = towards.norm();
            if distance == 0.0 {
                continue;
            }
            let closing = -towards.dot(&relative) / distance;
            let horizon = contact + closing * closing / alpha;
            if closing > 0.0
                && distance - contact < horizon
                && most.is_none_or(|(c, _, _)| closing > c)
            {
                most = Some((closing, towards / distance, robot));
            }
        }
        let Some((_, ahead, robot)) = most else {
            return Vector::<D>::zeros();
        };
        let right = right_of(&ahead);
        let sideways = own - ahead * own.dot(&ahead);
        let past = if robot || sideways.norm() <= 1e-3 * own.norm() {
            right
        } else {
            sideways / sideways.norm()
        };
        past * (0.5 * alpha)
    }

    /// When no input in the limit meets every barrier: the input that falls least short of them
    /// (their largest shortfall as small as it can be, then nearest braking at `alpha`), or,
    /// should that fail too, braking.
    fn fallback<const D: usize>(
        &self,
        solver: &mut SafeQp<D>,
        p: &SafeProblem<D>,
        velocity: Vector<D>,
        map_inverse: &SMatrix<f64, D, D>,
    ) -> Vector<D> {
        let brake = self.brake(velocity, map_inverse, p.limit);
        let mut least_short = SafeProblem {
            nominal: brake,
            soft_safety: true,
            ..*p
        };
        // Shortfalls in one unit (of acceleration along each normal), so none counts for more
        // because its robot is farther away.
        for h in &mut least_short.safety[..p.safety_len] {
            let length = h.normal.norm();
            if length > 0.0 {
                h.normal /= length;
                h.offset /= length;
            }
        }
        let s = solver.solve(&least_short);
        if s.status == QpStatus::Optimal && s.input.iter().all(|x| x.is_finite()) {
            s.input
        } else {
            brake
        }
    }

    /// The input that brakes at `alpha` against `velocity` (`map_inverse` of that
    /// acceleration), within `limit` (nothing to brake at rest).
    pub fn brake<const D: usize>(
        &self,
        velocity: Vector<D>,
        map_inverse: &SMatrix<f64, D, D>,
        limit: Option<InputLimit<D>>,
    ) -> Vector<D> {
        let speed = velocity.norm();
        let brake = if speed > 0.0 && speed.is_finite() {
            map_inverse * velocity * (-self.spec.braking_accel / speed)
        } else {
            Vector::<D>::zeros()
        };
        limit.map_or(brake, |l| l.clamp(brake))
    }
}

/// Which barriers the limit already meets, told before the barrier's own square roots and
/// divisions, so that a crowd of distant neighbours costs little. A half-space `n . q >= -s b`
/// is dropped when `min over the limit of n . q >= -s b`; every admitted input has `|q| <= L`,
/// so it is when `s b >= L |n|`, with `|n| = d` (the identity input map; `L` grown by the map's
/// norm otherwise). Write `w = |dv|` and `root = sqrt(2 A gap)`: `h >= root - w`,
/// `dp . dv >= -w d` and the tangential term is not negative, so
/// `b >= d (gamma (root - w)^3 - A w / root)`. Take `gamma K0^3 = L / s` and
/// `root >= w + K0 + D` with `D = A s w / (3 L)`: then `gamma (root - w)^3 >= L / s + A w / K0`
/// (as `(K0 + D)^3 >= K0^3 + 3 K0^2 D`) and `A w / root <= A w / K0`, so `s b >= L d`. At rest
/// this is the exact threshold.
#[derive(Clone, Copy, Debug, PartialEq)]
struct FarTests {
    pair: FarTest,
    obstacle: FarTest,
}

impl FarTests {
    fn new(spec: &SafetySpec, largest_input: f64) -> Option<FarTests> {
        if !(largest_input > 0.0 && largest_input.is_finite()) {
            return None;
        }
        let alpha = spec.braking_accel;
        Some(FarTests {
            pair: FarTest::new(
                spec,
                2.0 * spec.agent_radius,
                2.0 * alpha,
                0.5,
                largest_input,
            ),
            obstacle: FarTest::new(spec, spec.agent_radius, alpha, 1.0, largest_input),
        })
    }
}

/// [`FarTests`] for one kind of barrier: `root >= grow w + k0` beyond `contact`.
#[derive(Clone, Copy, Debug, PartialEq)]
struct FarTest {
    contact: f64,
    /// `1 / 2 A`.
    inverse_twice_braking: f64,
    k0: f64,
    /// `1 + A s / (3 L)`.
    grow: f64,
}

impl FarTest {
    fn new(spec: &SafetySpec, contact: f64, braking: f64, share: f64, largest: f64) -> FarTest {
        FarTest {
            contact: contact + spec.margin(),
            inverse_twice_braking: 0.5 / braking,
            k0: (largest / (share * spec.gamma)).cbrt(),
            grow: 1.0 + braking * share / (3.0 * largest),
        }
    }

    /// Whether the limit meets the barrier at squared distance `distance_squared` and squared
    /// relative speed `speed_squared` for certain; false on NaN. One part in 1e9 is kept in
    /// hand so that round-off never drops what the exact test keeps.
    fn implied(&self, distance_squared: f64, speed_squared: f64) -> bool {
        let root = self.grow * speed_squared.sqrt() + self.k0;
        let beyond = (self.contact + root * root * self.inverse_twice_braking) * (1.0 + 1e-9);
        distance_squared >= beyond * beyond
    }
}

/// How the distance bends as the robot moves past what it avoids: about a point (another
/// robot's centre: the distance grows with the tangential speed, `|dv_t|^2 / |dp|`), or not at
/// all (an obstacle's face through its nearest point). A convex obstacle's distance bends
/// between the two, so the flat reading is the conservative one there.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Bend {
    Point,
    Flat,
}

/// `share` of the barrier `h = sqrt(2 A (|dp| - contact)) + dp . dv / |dp|` as a half-space on
/// the own acceleration, `dp . a >= -share b`, for the relative position and velocity `dp`,
/// `dv` (own minus other's) and `A` the braking the pair (or the robot alone) brings; in contact,
/// apart at `A share`.
fn barrier<const D: usize>(
    dp: Vector<D>,
    dv: Vector<D>,
    contact: f64,
    bend: Bend,
    braking: f64,
    share: f64,
    gamma: f64,
) -> HalfSpace<D> {
    let distance = dp.norm();
    let gap = distance - contact;
    if gap <= 0.0 || distance == 0.0 {
        // In contact: apart at the braking acceleration (any direction when on top).
        let away = if distance > 0.0 {
            dp / distance
        } else {
            Vector::<D>::from_fn(|k, _| if k == 0 { 1.0 } else { 0.0 })
        };
        return HalfSpace {
            normal: away,
            offset: braking * share,
        };
    }
    let root = (2.0 * braking * gap).sqrt();
    let closing = dp.dot(&dv);
    let h = root + closing / distance;
    let tangential = match bend {
        Bend::Point => dv.norm_squared() - closing * closing / (distance * distance),
        Bend::Flat => 0.0,
    };
    let b = gamma * h * h * h * distance + braking * closing / root + tangential;
    HalfSpace {
        normal: dp,
        offset: -share * b,
    }
}

/// The unit vector to the right of `ahead` (a unit vector): in the plane `ahead` turned by
/// -90 degrees; in space its cross product with the vertical, or `+x` looking straight up or
/// down.
fn right_of<const D: usize>(ahead: &Vector<D>) -> Vector<D> {
    let (x, y) = (ahead[0], ahead[1]);
    let horizontal = (x * x + y * y).sqrt();
    if horizontal < 1e-6 {
        return Vector::<D>::from_fn(|k, _| if k == 0 { 1.0 } else { 0.0 });
    }
    Vector::<D>::from_fn(|k, _| match k {
        0 => y / horizontal,
        1 => -x / horizontal,
        _ => 0.0,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use swarm_types::Vec2;

    fn filter() -> SafetyFilter {
        SafetyFilter::new(
            SafetySpec {
                agent_radius: 0.15,
                braking_accel: 1.0,
                gamma: 1.0,
                relaxation_weight: 1.0e3,
                // The barrier exactly at two radii, as the formulas below are worked out.
                margin: Some(0.0),
            },
            None,
        )
    }

    /// Two robots closing head on: braking at the last moment the barrier allows, each at
    /// `alpha`, stops them 2 r apart, so the barrier is zero exactly there.
    #[test]
    fn the_barrier_is_zero_where_braking_at_alpha_just_stops_two_robots_at_contact() {
        let f = filter();
        // Closing at 2 m/s: each brakes at 1 m/s^2 from 1 m/s, covering 0.5 m; 1 m apart in
        // all plus 2 r = 0.3.
        let h = f.pair_half_space::<2>(Vec2::new(1.3, 0.0), Vec2::new(-2.0, 0.0));
        // h = 0, so b = 2 alpha closing / root + |dv|^2 - closing^2 / d^2 = -2.6 + 4 - 4: robot
        // i's half is dp . a_i >= 1.3 with dp = (-1.3, 0), that is a_x <= -1: brake at alpha.
        assert!((h.offset - 1.3).abs() < 1e-12, "{h:?}");
        assert!((h.normal - Vec2::new(-1.3, 0.0)).norm() < 1e-12);
    }

    #[test]
    fn robots_apart_and_separating_constrain_nothing_within_the_limit() {
        let f = filter();
        let h = f.pair_half_space::<2>(Vec2::new(3.0, 0.0), Vec2::new(0.5, 0.0));
        let limit = InputLimit::Norm { radius: 1.0 };
        let lowest = limit.support(-h.normal, Vec2::zeros());
        assert!(h.normal.dot(&lowest) >= h.offset, "{h:?}");
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(3000))]

        /// What the far tests pass over is what the full test drops: the same problem with and
        /// without them, for robots and obstacles at any distance and speed, each kind of
        /// limit, in the plane through a differential drive's input map and in space.
        #[test]
        fn the_far_tests_drop_only_what_the_limit_already_meets(
            seed in proptest::collection::vec((-4.0f64..4.0, -4.0f64..4.0, -2.0f64..2.0), 12),
            speed in (-2.0f64..2.0, -2.0f64..2.0, -1.0f64..1.0),
            scale in 0.02f64..1.5,
            radius in 0.3f64..4.0,
            shape in 0usize..3,
            heading in -3.2f64..3.2,
        ) {
            let f = filter();
            let mut m = Measurement {
                neighbour_count: 8,
                obstacle_count: 4,
                own_velocity: [speed.0, speed.1, speed.2],
                ..Measurement::default()
            };
            for (k, &(x, y, z)) in seed.iter().enumerate() {
                let at = [x * scale, y * scale, z * scale];
                if k < 8 {
                    m.neighbours[k].relative_position = at;
                    m.neighbours[k].relative_velocity = [y - z, x, 0.5 * z];
                } else {
                    m.obstacles[k - 8] = at;
                }
            }
            let nominal2 = nalgebra::Vector2::new(speed.1, speed.0);
            let limit2 = match shape {
                0 => InputLimit::Norm { radius },
                1 => InputLimit::Box(swarm_types::bounds::InputBox::symmetric(
                    nalgebra::Vector2::new(radius, 0.5 * radius),
                )),
                _ => InputLimit::Norm { radius: 0.5 * radius },
            };
            let drive = crate::input_map::input_map(
                swarm_types::config::DynamicsKind::DifferentialDrive, heading, speed.0, 0.05,
            );
            for map in [nalgebra::Matrix2::identity(), drive] {
                let far = f.far_tests(&map, Some(limit2));
                let fast = f.problem_with(&m, &map, nominal2, (None, Some(limit2)), far);
                let full = f.problem_with(&m, &map, nominal2, (None, Some(limit2)), None);
                proptest::prop_assert_eq!(fast, full);
            }
            let limit3 = InputLimit::<3>::Norm { radius };
            let nominal3 = nalgebra::Vector3::new(speed.1, speed.0, speed.2);
            let identity3 = nalgebra::Matrix3::identity();
            let far = f.far_tests(&identity3, Some(limit3));
            let fast = f.problem_with(&m, &identity3, nominal3, (None, Some(limit3)), far);
            let full = f.problem_with(&m, &identity3, nominal3, (None, Some(limit3)), None);
            proptest::prop_assert_eq!(fast, full);
        }
    }

    /// The far tests must pass over most of a calm lattice, or they cost without saving: at
    /// rest, a neighbour 1 m away with the limit 1.5 (the exact threshold, 0.83 m, is met).
    #[test]
    fn a_neighbour_a_spacing_away_at_rest_is_passed_over() {
        let f = filter();
        let tests = FarTests::new(&f.spec, 1.5).unwrap();
        assert!(tests.pair.implied(1.0, 0.0));
        assert!(!tests.pair.implied(0.8 * 0.8, 0.0));
        assert!(!tests.pair.implied(f64::NAN, 0.0));
    }

    #[test]
    fn braking_opposes_the_velocity_within_the_limit() {
        let f = filter();
        let v = Vec2::new(3.0, 4.0);
        let limit = Some(InputLimit::Norm { radius: 0.5 });
        let identity = nalgebra::Matrix2::identity();
        assert!((f.brake(v, &identity, limit) - Vec2::new(-0.3, -0.4)).norm() < 1e-12);
        assert_eq!(f.brake(Vec2::zeros(), &identity, limit), Vec2::zeros());
    }
}
