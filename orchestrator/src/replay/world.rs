//! `--world`: the dynamics re-integrated from the recorded applied inputs, every recorded state
//! and measurement compared with the world's own, bit for bit.

use super::Divergence;
use swarm_model::messages::Measurement;
use swarm_model::Scenario;
use swarm_recording::schema::{StateRecord, TickRecord};
use swarm_world::World;

/// The world re-integrated from the recorded inputs, from its first recorded state on (tick 0
/// for a full recording, each window's first state in a black box).
pub(super) struct WorldReplay {
    world: World,
    /// The world holds the recorded tick's state.
    synced: bool,
    /// ... and the inputs of the tick before, so sensing can be compared too.
    sensing_known: bool,
    ids: Vec<u32>,
    sensed: Measurement,
    pub(super) states_compared: u64,
    pub(super) measurements_compared: u64,
    pub(super) divergence: Option<Divergence>,
}

impl WorldReplay {
    pub(super) fn new(scenario: &Scenario) -> WorldReplay {
        WorldReplay {
            world: World::new(scenario),
            synced: false,
            sensing_known: false,
            ids: scenario.ids(),
            sensed: Measurement::default(),
            states_compared: 0,
            measurements_compared: 0,
            divergence: None,
        }
    }

    fn diverge(&mut self, what: &'static str, i: usize, field: String, a: String, b: String) {
        if self.divergence.is_none() {
            self.divergence = Some(Divergence {
                what,
                tick: self.world.tick(),
                t: self.world.time(),
                agent: self.ids[i],
                field,
                recorded: a,
                replayed: b,
            });
        }
    }

    pub(super) fn state(&mut self, s: &StateRecord) {
        let bodies: Vec<_> = s.bodies.iter().map(|b| b.1).collect();
        if bodies.len() != self.world.len() {
            return;
        }
        if !self.synced || self.world.tick() != s.tick {
            // The first state, or the first after a gap: start from it.
            let inputs = self.world.last_inputs().to_vec();
            self.world.restore(s.tick, &bodies, &inputs);
            self.synced = true;
            self.sensing_known = false;
            return;
        }
        self.states_compared += 1;
        for (i, (recorded, replayed)) in bodies.iter().zip(self.world.bodies()).enumerate() {
            if recorded != replayed {
                let (a, b) = (format!("{recorded:?}"), format!("{replayed:?}"));
                self.diverge("state", i, "body".into(), a, b);
                return;
            }
        }
    }

    pub(super) fn measurement(&mut self, i: usize, m: &Measurement) {
        if !self.synced || !self.sensing_known || self.world.tick() != m.tick {
            return;
        }
        self.world.sense(i, &mut self.sensed);
        self.sensed.release_ns = m.release_ns;
        self.sensed.published_ns = m.published_ns;
        self.measurements_compared += 1;
        let same = self.sensed.neighbours() == m.neighbours()
            && Measurement {
                neighbours: self.sensed.neighbours,
                ..*m
            } == self.sensed;
        if !same {
            let (a, b) = (format!("{m:?}"), format!("{:?}", self.sensed));
            self.diverge("measurement", i, "measurement".into(), a, b);
        }
    }

    pub(super) fn tick(&mut self, t: &TickRecord) {
        if !self.synced || self.world.tick() != t.tick || t.agents.len() != self.world.len() {
            // A tick the recording holds no state before (a black box window's first ticks).
            self.synced = false;
            return;
        }
        let inputs: Vec<_> = t.agents.iter().map(|a| a.input).collect();
        self.world.step(&inputs);
        self.sensing_known = true;
    }
}
