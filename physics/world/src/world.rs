//! The true world: every robot's state, the disturbances, and what each robot senses.
//! State and stepping are kept apart from controllers: the world only takes inputs.

use crate::dynamics::BodyState;
use swarm_model::messages::{
    Measurement, NeighbourMeasurement, MAX_NEIGHBOURS, MESSAGE_FORMAT_VERSION,
};
use swarm_model::scenario::Scenario;
use swarm_model::{SensingGrid, SensingRange, Vec2};

#[derive(Clone, Copy, Debug)]
struct Disturbance {
    agent: usize,
    start: f64,
    end: f64,
    velocity: Vec2,
}

/// The swarm's true state at tick `tick`, time `tick * dt`.
#[derive(Clone, Debug)]
pub struct World {
    tick: u64,
    dt: f64,
    /// The bodies' positions and the grid over them, rebuilt whenever the bodies move: each
    /// agent's sensing looks at 9 cells, not at the whole swarm.
    positions: Vec<Vec2>,
    grid: SensingGrid,
    ids: Vec<u32>,
    has_gps: Vec<bool>,
    bodies: Vec<BodyState>,
    last_inputs: Vec<Vec2>,
    disturbances: Vec<Disturbance>,
}

impl World {
    /// The world at the scenario's start.
    pub fn new(scenario: &Scenario) -> World {
        let range = SensingRange::new(scenario.sensing.lambda);
        let mut world = World {
            tick: 0,
            dt: scenario.simulation.dt,
            positions: Vec::with_capacity(scenario.agents.len()),
            grid: SensingGrid::new(range),
            ids: scenario.ids(),
            has_gps: scenario.agents.iter().map(|a| a.is_leader()).collect(),
            bodies: scenario
                .agents
                .iter()
                .map(|a| BodyState::new(a.dynamics, a.initial_position, a.initial_velocity))
                .collect(),
            last_inputs: vec![Vec2::zeros(); scenario.agents.len()],
            // Validation guarantees every disturbance names an agent of the swarm.
            disturbances: scenario
                .disturbances
                .iter()
                .filter_map(|d| {
                    Some(Disturbance {
                        agent: scenario.index_of(d.agent)?,
                        start: d.start,
                        end: d.end,
                        velocity: Vec2::new(d.velocity[0], d.velocity[1]),
                    })
                })
                .collect(),
        };
        world.moved();
        world
    }

    /// The bodies moved: positions and grid anew (allocation-free after the first time).
    fn moved(&mut self) {
        self.positions.clear();
        self.positions
            .extend(self.bodies.iter().map(BodyState::position));
        self.grid.rebuild(&self.positions);
    }

    /// Puts the world in the state of a recorded tick (bodies and the inputs applied on the
    /// tick before, which neighbours sense), so that [`World::sense`] gives what was sensed then.
    /// `bodies` and `last_inputs` must be sized for this world.
    pub fn restore(&mut self, tick: u64, bodies: &[BodyState], last_inputs: &[Vec2]) {
        self.tick = tick;
        self.bodies.copy_from_slice(bodies);
        self.last_inputs.copy_from_slice(last_inputs);
        self.moved();
    }

    /// The inputs applied on the previous tick, by agent index.
    pub fn last_inputs(&self) -> &[Vec2] {
        &self.last_inputs
    }

    pub fn tick(&self) -> u64 {
        self.tick
    }

    /// Mission time, `tick * dt` (computed, not accumulated, so it does not drift).
    pub fn time(&self) -> f64 {
        self.tick as f64 * self.dt
    }

    pub fn len(&self) -> usize {
        self.bodies.len()
    }

    pub fn is_empty(&self) -> bool {
        self.bodies.is_empty()
    }

    pub fn bodies(&self) -> &[BodyState] {
        &self.bodies
    }

    pub fn position(&self, i: usize) -> Vec2 {
        self.bodies[i].position()
    }

    /// Writes into `out` what agent `i` senses now: its own odometry (and GPS for leaders) and
    /// every neighbour within range, in index order; past [`MAX_NEIGHBOURS`] the nearest are kept
    /// (of neighbours exactly as far as the farthest kept, the first the grid visits).
    pub fn sense(&self, i: usize, out: &mut Measurement) {
        let me = &self.bodies[i];
        let (p, v) = (me.position(), me.velocity());
        out.format_version = MESSAGE_FORMAT_VERSION;
        out.agent_id = self.ids[i];
        out.tick = self.tick;
        out.time = self.time();
        out.own_velocity = v.into();
        out.own_heading = me.heading();
        out.own_speed = me.speed();
        out.has_own_position = u32::from(self.has_gps[i]);
        out.own_position = if self.has_gps[i] { p.into() } else { [0.0; 2] };
        let mut count = 0usize;
        let mut dropped = 0u32;
        let (bodies, ids, inputs) = (&self.bodies, &self.ids, &self.last_inputs);
        self.grid.for_each_neighbour(&self.positions, i, |j| {
            let other = &bodies[j];
            let rel = other.position() - p;
            let entry = NeighbourMeasurement {
                id: ids[j],
                // The neighbour's index, to put them in index order below.
                _reserved: j as u32,
                relative_position: rel.into(),
                relative_velocity: (other.velocity() - v).into(),
                last_input: inputs[j].into(),
            };
            if count < MAX_NEIGHBOURS {
                out.neighbours[count] = entry;
                count += 1;
                return;
            }
            // Full: the new one replaces the farthest kept, if it is nearer.
            dropped += 1;
            let norm = |n: &NeighbourMeasurement| Vec2::from(n.relative_position).norm();
            let (far, far_dist) = out
                .neighbours
                .iter()
                .enumerate()
                .map(|(k, n)| (k, norm(n)))
                .fold((0, f64::MIN), |best, x| if x.1 > best.1 { x } else { best });
            if rel.norm() < far_dist {
                out.neighbours[far] = entry;
            }
        });
        // In index order, as an all-pairs loop would list them (the grid visits by cell).
        out.neighbours[..count].sort_unstable_by_key(|n| n._reserved);
        for n in &mut out.neighbours[..count] {
            n._reserved = 0;
        }
        out.neighbour_count = count as u32;
        out.neighbours_dropped = dropped;
    }

    /// Integrates every body over one step with `inputs` (by agent index) held constant.
    pub fn step(&mut self, inputs: &[Vec2]) {
        let t = self.time();
        for (i, body) in self.bodies.iter_mut().enumerate() {
            let mut drift = Vec2::zeros();
            for d in &self.disturbances {
                if d.agent == i && t >= d.start && t < d.end {
                    drift += d.velocity;
                }
            }
            *body = body.step(inputs[i], drift, self.dt);
        }
        self.last_inputs.copy_from_slice(inputs);
        self.tick += 1;
        self.moved();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const CASE_III: &str = include_str!("../../../scenarios/paper-case-iii.toml");

    #[test]
    fn agents_sense_neighbours_in_range_only_with_relative_data() {
        let s = Scenario::from_toml(CASE_III, "t").unwrap();
        let w = World::new(&s);
        let mut m = Measurement::default();
        let seven = s.index_of(7).unwrap();
        w.sense(seven, &mut m);
        let ids: Vec<u32> = m.neighbours().iter().map(|n| n.id).collect();
        assert_eq!(ids, vec![3, 4]);
        assert_eq!(m.has_own_position, 0);
        let n3 = m.neighbour(3).unwrap();
        let expected = w.position(s.index_of(3).unwrap()) - w.position(seven);
        assert_eq!(Vec2::from(n3.relative_position), expected);
        w.sense(0, &mut m);
        assert_eq!(m.has_own_position, 1);
    }

    #[test]
    fn disturbance_drifts_only_its_agent_in_its_window() {
        let s = Scenario::from_toml(CASE_III, "t").unwrap();
        let mut w = World::new(&s);
        let three = s.index_of(3).unwrap();
        let six = s.index_of(6).unwrap();
        let (p3, p6) = (w.position(three), w.position(six));
        let zero = vec![Vec2::zeros(); w.len()];
        w.step(&zero);
        let dt = s.simulation.dt;
        let v0 = Vec2::new(0.25, 0.0);
        assert!((w.position(three) - (p3 + (v0 + Vec2::new(-0.25, 0.2)) * dt)).norm() < 1e-15);
        assert!((w.position(six) - (p6 + v0 * dt)).norm() < 1e-15);
        assert_eq!(w.tick(), 1);
    }

    #[test]
    fn crowded_sensing_keeps_the_nearest_and_counts_the_rest() {
        let s = Scenario::from_toml(CASE_III, "t").unwrap();
        let mut w = World::new(&s);
        // 40 extra bodies at distances 0.5, 0.52, ... from agent 1 (index 0).
        let p0 = w.position(0);
        for k in 0..40 {
            let a = k as f64 * 0.7;
            let r = 0.5 + 0.02 * k as f64;
            let pos = p0 + Vec2::new(a.cos(), a.sin()) * r;
            w.bodies.push(BodyState::DoubleIntegrator {
                position: pos,
                velocity: Vec2::zeros(),
            });
            w.ids.push(100 + k);
            w.has_gps.push(false);
            w.last_inputs.push(Vec2::zeros());
        }
        w.moved();
        let mut m = Measurement::default();
        w.sense(0, &mut m);
        let in_range = (1..w.len())
            .filter(|&j| w.grid.range().senses(p0, w.position(j)))
            .count();
        assert_eq!(m.neighbour_count as usize, MAX_NEIGHBOURS);
        assert_eq!(m.neighbours_dropped as usize, in_range - MAX_NEIGHBOURS);
        let mut dists: Vec<f64> = (1..w.len())
            .map(|j| (w.position(j) - p0).norm())
            .filter(|&d| w.grid.range().reaches(d))
            .collect();
        dists.sort_by(f64::total_cmp);
        let farthest_kept = m
            .neighbours()
            .iter()
            .map(|n| Vec2::from(n.relative_position).norm())
            .fold(0.0, f64::max);
        assert!((farthest_kept - dists[MAX_NEIGHBOURS - 1]).abs() < 1e-12);
    }
}
