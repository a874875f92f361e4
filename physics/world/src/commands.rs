//! What physics does with the commands it receives: accept this tick's valid command, discard
//! late ones, reject malformed ones, hold the last good command on a miss, and brake an agent
//! to a safe stop after too many misses in a row. Every case is counted per agent.

use crate::dynamics::BodyState;
use serde::{Deserialize, Serialize};
use swarm_model::messages::{Command, MESSAGE_FORMAT_VERSION};
use swarm_model::scenario::{Actuation, Scenario};
use swarm_model::{Dimension, InputLimit, Vec3};

/// Deceleration gain of the safe stop (1/s): `u = -SAFE_STOP_GAIN * v`, within the bounds.
pub const SAFE_STOP_GAIN: f64 = 2.0;
/// After a safe stop, the input goes from the brake to the agent's commands over this long (s),
/// linearly, so a controller that comes back (often restarted, with fresh state) does not jerk
/// the robot.
pub const RECOVERY_RAMP_S: f64 = 0.1;
/// Fault events kept per run; later ones are only counted. Reserved up front so recording a
/// fault never allocates in the loop.
const MAX_FAULT_EVENTS: usize = 4096;

/// Per-agent counts of a run.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct AgentCounts {
    pub id: u32,
    /// Commands applied on time.
    pub accepted: u64,
    /// Ticks without a valid command for the tick by the deadline: the held command was applied.
    pub deadline_misses: u64,
    /// Commands that arrived for an earlier tick, discarded.
    pub late_discarded: u64,
    /// Commands with NaN, infinity, values outside the input bounds, a wrong agent id or
    /// message format, for a later tick, or duplicates, discarded (the sum of `rejections` but
    /// `stale`).
    pub rejected: u64,
    /// Every discarded command by its reason.
    pub rejections: RejectionCounts,
    /// Ticks on which the safe stop was applied.
    pub safe_stop_ticks: u64,
    /// Times the agent answered again after a safe stop.
    #[serde(default)]
    pub recoveries: u64,
    /// Ticks on which the input was blended from the brake back to the agent's command.
    #[serde(default)]
    pub recovery_ramp_ticks: u64,
    /// Ticks physics itself could not serve (its stalls): neither accepted nor missed, so
    /// `accepted + deadline_misses + coasted_ticks` is every tick.
    #[serde(default)]
    pub coasted_ticks: u64,
}

/// Discarded commands of one agent, by reason.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct RejectionCounts {
    /// NaN or infinity in the input.
    pub not_finite: u64,
    /// Outside the scenario's input bounds.
    pub out_of_bounds: u64,
    /// Carrying another agent's id.
    pub wrong_agent: u64,
    /// Of another message format version.
    pub wrong_format: u64,
    /// A second command for a tick that already has one.
    pub duplicate: u64,
    /// For a tick that has not started: no well-behaved agent sends one.
    pub future_tick: u64,
    /// For an earlier tick: it came after its deadline (the same count as `late_discarded`).
    pub stale: u64,
}

impl RejectionCounts {
    fn count(&mut self, why: Rejection) {
        let slot = match why {
            Rejection::NotFinite => &mut self.not_finite,
            Rejection::OutOfBounds => &mut self.out_of_bounds,
            Rejection::WrongAgent => &mut self.wrong_agent,
            Rejection::WrongFormat => &mut self.wrong_format,
            Rejection::Duplicate => &mut self.duplicate,
            Rejection::FutureTick => &mut self.future_tick,
            Rejection::Stale => &mut self.stale,
        };
        *slot += 1;
    }

    /// The counts of every agent in `agents`, summed.
    pub fn total<'a>(agents: impl IntoIterator<Item = &'a AgentCounts>) -> RejectionCounts {
        let mut total = RejectionCounts::default();
        for a in agents {
            total.add(&a.rejections);
        }
        total
    }

    /// Adds `other`'s counts to these.
    pub fn add(&mut self, other: &RejectionCounts) {
        self.not_finite += other.not_finite;
        self.out_of_bounds += other.out_of_bounds;
        self.wrong_agent += other.wrong_agent;
        self.wrong_format += other.wrong_format;
        self.duplicate += other.duplicate;
        self.future_tick += other.future_tick;
        self.stale += other.stale;
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FaultKind {
    /// Too many misses in a row: the safe stop took over.
    SafeStop,
    /// The agent answered again after a safe stop.
    Recovered,
    /// A command was rejected (the first of each agent is kept as an event).
    RejectedCommand,
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct FaultEvent {
    pub agent: u32,
    pub kind: FaultKind,
    pub tick: u64,
    /// Mission time (s).
    pub t: f64,
    /// Why the command was rejected, for `rejected-command` events.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reason: Option<Rejection>,
}

/// Why a command was discarded.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Rejection {
    WrongFormat,
    WrongAgent,
    NotFinite,
    OutOfBounds,
    Duplicate,
    FutureTick,
    Stale,
}

/// Which input physics applied to an agent on a tick.
#[repr(u8)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Applied {
    /// This tick's command, accepted on time.
    #[default]
    Fresh = 0,
    /// No valid command by the deadline: the last valid one, held.
    Held = 1,
    /// The safe stop's brake.
    Braked = 2,
    /// The blend from the brake back to the agent's command after a safe stop.
    Ramp = 3,
    /// Physics itself could not serve the tick: the last input, kept.
    Coasted = 4,
}

impl Applied {
    pub const ALL: [Applied; 5] = [
        Applied::Fresh,
        Applied::Held,
        Applied::Braked,
        Applied::Ramp,
        Applied::Coasted,
    ];

    pub fn from_u8(v: u8) -> Option<Applied> {
        Applied::ALL.get(usize::from(v)).copied()
    }

    pub fn name(self) -> &'static str {
        match self {
            Applied::Fresh => "fresh",
            Applied::Held => "held",
            Applied::Braked => "braked",
            Applied::Ramp => "ramp",
            Applied::Coasted => "coasted",
        }
    }
}

impl Rejection {
    pub const ALL: [Rejection; 7] = [
        Rejection::WrongFormat,
        Rejection::WrongAgent,
        Rejection::NotFinite,
        Rejection::OutOfBounds,
        Rejection::Duplicate,
        Rejection::FutureTick,
        Rejection::Stale,
    ];

    /// The code a recording stores: 1 + the index in [`Rejection::ALL`] (0 is "accepted").
    pub fn code(self) -> u8 {
        Rejection::ALL
            .iter()
            .position(|&r| r == self)
            .map_or(0, |k| k as u8 + 1)
    }

    /// The rejection of a recorded code; `Ok(None)` is "accepted".
    pub fn from_code(code: u8) -> Result<Option<Rejection>, u8> {
        match code {
            0 => Ok(None),
            c => Rejection::ALL
                .get(usize::from(c) - 1)
                .copied()
                .map(Some)
                .ok_or(c),
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Rejection::WrongFormat => "wrong-format",
            Rejection::WrongAgent => "wrong-agent",
            Rejection::NotFinite => "not-finite",
            Rejection::OutOfBounds => "out-of-bounds",
            Rejection::Duplicate => "duplicate",
            Rejection::FutureTick => "future-tick",
            Rejection::Stale => "stale",
        }
    }
}

/// The command state of every agent.
pub struct CommandBook {
    ids: Vec<u32>,
    limits: Vec<Option<InputLimit<3>>>,
    /// Agents whose controller works in the plane: an input with a `z` part is out of their
    /// input set (a differential drive's `(a, omega)`, or a planar scenario's acceleration).
    planar: Vec<bool>,
    /// The input applied to each agent this tick, and which it was.
    inputs: Vec<Vec3>,
    applied: Vec<Applied>,
    /// With [`Actuation::NextTick`]: the inputs decided this tick, applied from the next one.
    decided: Option<(Vec<Vec3>, Vec<Applied>)>,
    /// The last valid command of each agent (what the recorder sees).
    held: Vec<Command>,
    fresh: Vec<bool>,
    consecutive_misses: Vec<u32>,
    safe_stopped: Vec<bool>,
    /// A command of any kind came from the agent this tick.
    heard: Vec<bool>,
    safe_stop_after: u32,
    /// Ticks of the recovery ramp, and how many each agent has left.
    ramp_ticks: u32,
    ramp_left: Vec<u32>,
    pub counts: Vec<AgentCounts>,
    pub faults: Vec<FaultEvent>,
    pub faults_not_kept: u64,
}

impl CommandBook {
    /// `safe_stop_after`: misses in a row before the safe stop takes over.
    pub fn new(scenario: &Scenario, safe_stop_after: u32) -> Self {
        let ids = scenario.ids();
        let n = ids.len();
        CommandBook {
            limits: scenario.input_limits(),
            planar: (0..n)
                .map(|i| scenario.controller_dimension(i) == Dimension::Plane)
                .collect(),
            inputs: vec![Vec3::zeros(); n],
            // Under next-tick actuation nothing is decided before tick 0: the first tick holds
            // the zero command every agent's held command starts as.
            applied: vec![
                match scenario.simulation.actuation {
                    Actuation::AtSample => Applied::Fresh,
                    Actuation::NextTick => Applied::Held,
                };
                n
            ],
            decided: (scenario.simulation.actuation == Actuation::NextTick)
                .then(|| (vec![Vec3::zeros(); n], vec![Applied::Held; n])),
            held: ids
                .iter()
                .map(|&id| Command {
                    agent_id: id,
                    format_version: MESSAGE_FORMAT_VERSION,
                    ..Command::default()
                })
                .collect(),
            fresh: vec![false; n],
            consecutive_misses: vec![0; n],
            safe_stopped: vec![false; n],
            heard: vec![false; n],
            safe_stop_after: safe_stop_after.max(1),
            ramp_ticks: ((RECOVERY_RAMP_S / scenario.simulation.dt).round() as u32).max(1),
            ramp_left: vec![0; n],
            counts: ids
                .iter()
                .map(|&id| AgentCounts {
                    id,
                    ..AgentCounts::default()
                })
                .collect(),
            faults: Vec::with_capacity(MAX_FAULT_EVENTS),
            faults_not_kept: 0,
            ids,
        }
    }

    pub fn begin_tick(&mut self) {
        self.fresh.fill(false);
        self.heard.fill(false);
    }

    pub fn has_fresh(&self, agent: usize) -> bool {
        self.fresh[agent]
    }

    /// True when physics should wait for this agent in lockstep: not given up on.
    pub fn is_expected(&self, agent: usize) -> bool {
        !self.safe_stopped[agent]
    }

    pub fn is_safe_stopped(&self, agent: usize) -> bool {
        self.safe_stopped[agent]
    }

    /// Agents the collection still waits for this tick: expected, and without a command yet.
    /// A safe-stopped agent is not waited for (each tick would wait its whole deadline for a
    /// dead one) until it is heard from again: a command of its for an earlier tick, read at
    /// the start of this one, says it lives but answers late in the tick (a remote agent over
    /// a slow link), and it is then waited for like the others, so it can rejoin.
    pub fn pending(&self) -> usize {
        (0..self.ids.len())
            .filter(|&a| !self.fresh[a] && (!self.safe_stopped[a] || self.heard[a]))
            .count()
    }

    /// Agents without a valid command this tick.
    pub fn misses(&self) -> usize {
        self.fresh.iter().filter(|f| !**f).count()
    }

    /// Every agent's rejections, summed.
    pub fn rejection_totals(&self) -> RejectionCounts {
        RejectionCounts::total(&self.counts)
    }

    fn check(&self, agent: usize, c: &Command) -> Result<(), Rejection> {
        if c.format_version != MESSAGE_FORMAT_VERSION {
            return Err(Rejection::WrongFormat);
        }
        if c.agent_id != self.ids[agent] {
            return Err(Rejection::WrongAgent);
        }
        let u = Vec3::from(c.input);
        if !u.iter().all(|x| x.is_finite()) {
            return Err(Rejection::NotFinite);
        }
        if self.planar[agent] && u.z != 0.0 {
            return Err(Rejection::OutOfBounds);
        }
        if self.limits[agent].is_some_and(|b| !b.admits(u)) {
            return Err(Rejection::OutOfBounds);
        }
        Ok(())
    }

    /// Takes a command received for agent `agent` during tick `tick`: `Ok` when it was accepted
    /// as this tick's command, otherwise why not.
    pub fn offer(&mut self, agent: usize, tick: u64, t: f64, c: &Command) -> Result<(), Rejection> {
        self.heard[agent] = true;
        if c.tick < tick {
            self.counts[agent].late_discarded += 1;
            self.counts[agent].rejections.count(Rejection::Stale);
            return Err(Rejection::Stale);
        }
        if let Err(why) = self.check(agent, c) {
            if self.counts[agent].rejected == 0 {
                self.push_fault(agent, FaultKind::RejectedCommand, tick, t, Some(why));
            }
            self.reject(agent, why);
            return Err(why);
        }
        if c.tick > tick {
            self.reject(agent, Rejection::FutureTick);
            return Err(Rejection::FutureTick);
        }
        if self.fresh[agent] {
            self.reject(agent, Rejection::Duplicate);
            return Err(Rejection::Duplicate);
        }
        self.held[agent] = *c;
        self.fresh[agent] = true;
        Ok(())
    }

    fn reject(&mut self, agent: usize, why: Rejection) {
        self.counts[agent].rejected += 1;
        self.counts[agent].rejections.count(why);
    }

    fn push_fault(
        &mut self,
        agent: usize,
        kind: FaultKind,
        tick: u64,
        t: f64,
        reason: Option<Rejection>,
    ) {
        if self.faults.len() < self.faults.capacity() {
            self.faults.push(FaultEvent {
                agent: self.ids[agent],
                kind,
                tick,
                t,
                reason,
            });
        } else {
            self.faults_not_kept += 1;
        }
    }

    /// Settles the tick: counts misses, decides the inputs (see [`CommandBook::inputs`]), and
    /// under next-tick actuation applies the ones decided last tick.
    pub fn settle(&mut self, tick: u64, t: f64, bodies: &[BodyState]) {
        self.decide(tick, t, bodies);
        if let Some((inputs, applied)) = &mut self.decided {
            std::mem::swap(&mut self.inputs, inputs);
            std::mem::swap(&mut self.applied, applied);
        }
    }

    /// This tick's decision, into `inputs` and `applied`.
    fn decide(&mut self, tick: u64, t: f64, bodies: &[BodyState]) {
        for (a, body) in bodies.iter().enumerate().take(self.ids.len()) {
            if self.fresh[a] {
                self.counts[a].accepted += 1;
                self.consecutive_misses[a] = 0;
                if self.safe_stopped[a] {
                    self.safe_stopped[a] = false;
                    self.counts[a].recoveries += 1;
                    self.ramp_left[a] = self.ramp_ticks;
                    self.push_fault(a, FaultKind::Recovered, tick, t, None);
                }
                (self.inputs[a], self.applied[a]) = self.ramped(a, body, Applied::Fresh);
                continue;
            }
            self.counts[a].deadline_misses += 1;
            self.consecutive_misses[a] = self.consecutive_misses[a].saturating_add(1);
            if !self.safe_stopped[a] && self.consecutive_misses[a] >= self.safe_stop_after {
                self.safe_stopped[a] = true;
                self.push_fault(a, FaultKind::SafeStop, tick, t, None);
            }
            if self.safe_stopped[a] {
                self.counts[a].safe_stop_ticks += 1;
                self.ramp_left[a] = 0;
                self.inputs[a] = self.brake(a, body);
                self.applied[a] = Applied::Braked;
            } else {
                (self.inputs[a], self.applied[a]) = self.ramped(a, body, Applied::Held);
            }
        }
    }

    /// Keeps every input as applied last (under next-tick actuation: as decided last, which
    /// was due now), but brakes a safe-stopped agent anew for its current state: for ticks
    /// physics itself could not serve (no agent is charged).
    pub fn coast(&mut self, bodies: &[BodyState]) {
        if let Some((inputs, applied)) = &mut self.decided {
            self.inputs.copy_from_slice(inputs);
            // Acting now, it will be a hold when the next served tick applies it again.
            for how in applied.iter_mut().filter(|h| **h == Applied::Fresh) {
                *how = Applied::Held;
            }
        }
        for (a, body) in bodies.iter().enumerate().take(self.ids.len()) {
            self.counts[a].coasted_ticks += 1;
            self.applied[a] = Applied::Coasted;
            if self.safe_stopped[a] {
                self.inputs[a] = self.brake(a, body);
            }
        }
    }

    /// The safe stop's input for agent `a`, within its bounds.
    fn brake(&self, a: usize, body: &BodyState) -> Vec3 {
        let brake = safe_stop_input(body);
        self.limits[a].map_or(brake, |b| b.clamp(brake))
    }

    /// The held command (applied as `how`), or during the recovery ramp the blend from the
    /// brake to it.
    fn ramped(&mut self, a: usize, body: &BodyState, how: Applied) -> (Vec3, Applied) {
        let command = Vec3::from(self.held[a].input);
        if self.ramp_left[a] == 0 {
            return (command, how);
        }
        self.ramp_left[a] -= 1;
        self.counts[a].recovery_ramp_ticks += 1;
        let w = f64::from(self.ramp_ticks - self.ramp_left[a]) / f64::from(self.ramp_ticks);
        let brake = self.brake(a, body);
        (brake + (command - brake) * w, Applied::Ramp)
    }

    /// The input applied to each agent this tick, by agent index: this tick's decision, or
    /// under next-tick actuation the last tick's.
    pub fn inputs(&self) -> &[Vec3] {
        &self.inputs
    }

    /// Which input each agent got this tick, by agent index.
    pub fn applied(&self) -> &[Applied] {
        &self.applied
    }

    /// The last valid command of every agent, for the recorder.
    pub fn held(&self) -> &[Command] {
        &self.held
    }
}

/// Brakes to rest: opposes the velocity of a double integrator, the forward speed of a
/// differential-drive robot (which stops turning).
pub fn safe_stop_input(body: &BodyState) -> Vec3 {
    match body {
        BodyState::DoubleIntegrator { .. } => -SAFE_STOP_GAIN * body.velocity(),
        BodyState::DifferentialDrive { .. } => Vec3::new(-SAFE_STOP_GAIN * body.speed(), 0.0, 0.0),
    }
}

#[cfg(test)]
mod tests;
