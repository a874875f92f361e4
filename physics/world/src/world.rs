//! The true world: every robot's state, the disturbances, and what each robot senses.
//! State and stepping are kept apart from controllers: the world only takes inputs.

use crate::dynamics::BodyState;
use swarm_model::messages::{
    Measurement, NeighbourMeasurement, MAX_NEIGHBOURS, MAX_OBSTACLES, MESSAGE_FORMAT_VERSION,
};
use swarm_model::obstacles::{Obstacle, ObstacleGrid};
use swarm_model::scenario::Scenario;
use swarm_model::{SensingGraph, SensingRange, Vec3};

#[derive(Clone, Copy, Debug)]
struct Disturbance {
    agent: usize,
    start: f64,
    end: f64,
    velocity: Vec3,
}

/// The swarm's true state at tick `tick`, time `tick * dt`.
#[derive(Clone, Debug)]
pub struct World {
    tick: u64,
    dt: f64,
    /// The bodies' positions and the sensing graph on them, rebuilt whenever the bodies move
    /// (through a grid: each pair near enough to matter is tested once).
    positions: Vec<Vec3>,
    /// The bodies' velocities, computed once per step (a differential drive's takes a sine and
    /// a cosine), not once per neighbour that senses it.
    velocities: Vec<Vec3>,
    graph: SensingGraph,
    ids: Vec<u32>,
    has_gps: Vec<bool>,
    bodies: Vec<BodyState>,
    last_inputs: Vec<Vec3>,
    disturbances: Vec<Disturbance>,
    obstacles: Vec<Obstacle>,
    /// The obstacles near each point, within the sensing range.
    obstacle_grid: ObstacleGrid,
}

impl World {
    /// The world at the scenario's start.
    pub fn new(scenario: &Scenario) -> World {
        let range = SensingRange::new(scenario.sensing.lambda);
        let mut world = World {
            tick: 0,
            dt: scenario.simulation.dt,
            positions: Vec::with_capacity(scenario.agents.len()),
            velocities: Vec::with_capacity(scenario.agents.len()),
            graph: SensingGraph::with_capacity(range, scenario.agents.len(), scenario.dimension),
            ids: scenario.ids(),
            has_gps: scenario.agents.iter().map(|a| a.is_leader()).collect(),
            bodies: scenario
                .agents
                .iter()
                .map(|a| BodyState::new(a.dynamics, a.initial_position, a.initial_velocity))
                .collect(),
            last_inputs: vec![Vec3::zeros(); scenario.agents.len()],
            obstacles: scenario.obstacles.clone(),
            obstacle_grid: ObstacleGrid::new(&scenario.obstacles, scenario.sensing.lambda),
            // Validation guarantees every disturbance names an agent of the swarm.
            disturbances: scenario
                .disturbances
                .iter()
                .filter_map(|d| {
                    Some(Disturbance {
                        agent: scenario.index_of(d.agent)?,
                        start: d.start,
                        end: d.end,
                        velocity: d.velocity,
                    })
                })
                .collect(),
        };
        world.moved();
        world
    }

    /// The bodies moved: positions, velocities and sensing graph anew (allocation-free after the
    /// first time, while the swarm is no more crowded than the graph has room for).
    fn moved(&mut self) {
        self.positions.clear();
        self.positions
            .extend(self.bodies.iter().map(BodyState::position));
        self.velocities.clear();
        self.velocities
            .extend(self.bodies.iter().map(BodyState::velocity));
        self.graph.rebuild(&self.positions);
    }

    /// Puts the world in the state of a recorded tick (bodies and the inputs applied on the
    /// tick before, which neighbours sense), so that [`World::sense`] gives what was sensed then.
    /// `bodies` and `last_inputs` must be sized for this world.
    pub fn restore(&mut self, tick: u64, bodies: &[BodyState], last_inputs: &[Vec3]) {
        self.tick = tick;
        self.bodies.copy_from_slice(bodies);
        self.last_inputs.copy_from_slice(last_inputs);
        self.moved();
    }

    /// The sensing graph now: its edges, the neighbours of each agent.
    pub fn sensing(&self) -> &SensingGraph {
        &self.graph
    }

    /// The inputs applied on the previous tick, by agent index.
    pub fn last_inputs(&self) -> &[Vec3] {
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

    pub fn position(&self, i: usize) -> Vec3 {
        self.bodies[i].position()
    }

    /// Writes into `out` what agent `i` senses now: its own odometry (and GPS for leaders) and
    /// every neighbour within range, in index order; past [`MAX_NEIGHBOURS`] the nearest are kept
    /// (of neighbours exactly as far as the farthest kept, the lowest index). Every field but
    /// the two publishing stamps is written; entries past the counts stay zero in a buffer
    /// where they were (a default one), so a buffer reused for another agent carries nothing
    /// of the last one: only the entries the last measurement used beyond this one's are
    /// cleared, which for an agent's own buffer, tick after tick, is almost never one.
    pub fn sense(&self, i: usize, out: &mut Measurement) {
        let used = (out.neighbour_count as usize).min(MAX_NEIGHBOURS);
        let obstacles_used = (out.obstacle_count as usize).min(MAX_OBSTACLES);
        let me = &self.bodies[i];
        let (p, v) = (self.positions[i], self.velocities[i]);
        out.format_version = MESSAGE_FORMAT_VERSION;
        out.agent_id = self.ids[i];
        out.tick = self.tick;
        out.time = self.time();
        out.own_velocity = v.into();
        out.own_heading = me.heading();
        out.own_speed = me.speed();
        out.has_own_position = u32::from(self.has_gps[i]);
        out.own_position = if self.has_gps[i] { p.into() } else { [0.0; 3] };
        // The neighbours' indices, ascending; past MAX_NEIGHBOURS the next one replaces the
        // farthest kept, if it is nearer.
        let mut found = [0u32; MAX_NEIGHBOURS];
        let mut count = 0usize;
        let mut dropped = 0u32;
        let positions = &self.positions;
        for &j in self.graph.neighbours(i) {
            if count < MAX_NEIGHBOURS {
                found[count] = j;
                count += 1;
                continue;
            }
            dropped += 1;
            let distance = |k: u32| (positions[k as usize] - p).norm();
            let (far, far_dist) = found
                .iter()
                .enumerate()
                .map(|(k, &n)| (k, distance(n)))
                .fold((0, f64::MIN), |best, x| if x.1 > best.1 { x } else { best });
            if distance(j) < far_dist {
                found[far] = j;
            }
        }
        if dropped > 0 {
            found[..count].sort_unstable();
        }
        for (slot, &j) in out.neighbours.iter_mut().zip(&found[..count]) {
            let j = j as usize;
            *slot = NeighbourMeasurement {
                id: self.ids[j],
                _reserved: 0,
                relative_position: (positions[j] - p).into(),
                relative_velocity: (self.velocities[j] - v).into(),
                last_input: self.last_inputs[j].into(),
            };
        }
        if used > count {
            out.neighbours[count..used].fill(NeighbourMeasurement::default());
        }
        out.neighbour_count = count as u32;
        out.neighbours_dropped = dropped;
        self.sense_obstacles(p, out, obstacles_used);
    }

    /// The nearest points of the obstacles in range of `p`, nearest first, at most
    /// [`MAX_OBSTACLES`] (an insertion into a fixed array: no allocation).
    fn sense_obstacles(&self, p: Vec3, out: &mut Measurement, used: usize) {
        let range = self.graph.range();
        let mut kept = [(f64::INFINITY, Vec3::zeros()); MAX_OBSTACLES];
        let mut count = 0;
        for &k in self.obstacle_grid.near(p) {
            let q = self.obstacles[k as usize].nearest_point(p);
            let d = (q - p).norm();
            if !range.reaches(d) {
                continue;
            }
            let mut at = count.min(MAX_OBSTACLES - 1);
            if count == MAX_OBSTACLES && d >= kept[at].0 {
                continue;
            }
            while at > 0 && kept[at - 1].0 > d {
                kept[at] = kept[at - 1];
                at -= 1;
            }
            kept[at] = (d, q);
            count = (count + 1).min(MAX_OBSTACLES);
        }
        for (slot, &(_, q)) in out.obstacles.iter_mut().zip(&kept[..count]) {
            *slot = (q - p).into();
        }
        if used > count {
            out.obstacles[count..used].fill([0.0; 3]);
        }
        out.obstacle_count = count as u32;
    }

    /// Integrates every body over one step with `inputs` (by agent index) held constant.
    pub fn step(&mut self, inputs: &[Vec3]) {
        let t = self.time();
        for (i, body) in self.bodies.iter_mut().enumerate() {
            let mut drift = Vec3::zeros();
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
        assert_eq!(Vec3::from(n3.relative_position), expected);
        w.sense(0, &mut m);
        assert_eq!(m.has_own_position, 1);
    }

    #[test]
    fn a_buffer_sensed_into_for_every_agent_in_turn_equals_a_fresh_one_each_time() {
        let s = Scenario::from_toml(CASE_III, "t").unwrap();
        let w = World::new(&s);
        let mut reused = Measurement::default();
        // Each agent after every other, so that counts rise and fall.
        for i in (0..w.len()).chain((0..w.len()).rev()) {
            let mut fresh = Measurement::default();
            w.sense(i, &mut fresh);
            w.sense(i, &mut reused);
            assert_eq!(reused, fresh, "agent index {i}");
        }
    }

    #[test]
    fn disturbance_drifts_only_its_agent_in_its_window() {
        let s = Scenario::from_toml(CASE_III, "t").unwrap();
        let mut w = World::new(&s);
        let three = s.index_of(3).unwrap();
        let six = s.index_of(6).unwrap();
        let (p3, p6) = (w.position(three), w.position(six));
        let zero = vec![Vec3::zeros(); w.len()];
        w.step(&zero);
        let dt = s.simulation.dt;
        let v0 = Vec3::new(0.25, 0.0, 0.0);
        assert!((w.position(three) - (p3 + (v0 + Vec3::new(-0.25, 0.2, 0.0)) * dt)).norm() < 1e-15);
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
            let pos = p0 + Vec3::new(a.cos(), a.sin(), 0.0) * r;
            w.bodies.push(BodyState::DoubleIntegrator {
                position: pos,
                velocity: Vec3::zeros(),
            });
            w.ids.push(100 + k);
            w.has_gps.push(false);
            w.last_inputs.push(Vec3::zeros());
        }
        w.moved();
        let mut m = Measurement::default();
        w.sense(0, &mut m);
        let in_range = (1..w.len())
            .filter(|&j| w.graph.range().senses(p0, w.position(j)))
            .count();
        assert_eq!(m.neighbour_count as usize, MAX_NEIGHBOURS);
        assert_eq!(m.neighbours_dropped as usize, in_range - MAX_NEIGHBOURS);
        let mut dists: Vec<f64> = (1..w.len())
            .map(|j| (w.position(j) - p0).norm())
            .filter(|&d| w.graph.range().reaches(d))
            .collect();
        dists.sort_by(f64::total_cmp);
        let farthest_kept = m
            .neighbours()
            .iter()
            .map(|n| Vec3::from(n.relative_position).norm())
            .fold(0.0, f64::max);
        assert!((farthest_kept - dists[MAX_NEIGHBOURS - 1]).abs() < 1e-12);
    }
}
