//! Deterministic replay of a recording: the recorded measurements fed to fresh controllers in
//! process, every command compared bit for bit with the one physics received; with `world`, the
//! dynamics re-integrated from the recorded applied inputs and compared with the recorded states
//! and measurements. Streams the file: memory stays bounded on an hour's recording.
//!
//! A controller steps exactly on the measurements it answered (an agent process answers only the
//! newest it finds), so the recorded commands say which ones: their tick names the measurement,
//! their `sequence` numbers the steps (1 again: a restarted, fresh controller; a jump: commands
//! lost after their step, from where the controller's state is unknown).

use agent::factory::{BuildError, ControllerFactory, NullControllers, PaperControllers};
use formation_controller::Controller;
use std::collections::VecDeque;
use std::path::Path;
use std::time::{Duration, Instant};
use swarm_model::messages::{Command, Measurement};
use swarm_model::{Scenario, ScenarioError};
use swarm_recording::schema::CommandRecord;
use swarm_recording::{ReadError, Recorded, Recording, RECORDING_FILE};

mod world;
use world::WorldReplay;

/// Measurements kept per agent while waiting for the command answering them.
const MAX_PENDING: usize = 4096;

#[derive(Clone, Debug, Default)]
pub struct ReplayOptions {
    /// Only this agent's commands.
    pub agent: Option<u32>,
    /// Compare commands of measurements from this mission time on (s).
    pub from: Option<f64>,
    /// ... up to this one.
    pub to: Option<f64>,
    /// Re-integrate the world too.
    pub world: bool,
    /// Replay against this scenario instead of the recorded one (the same agents, other
    /// parameters): where does a changed controller first answer differently?
    pub scenario: Option<std::path::PathBuf>,
}

#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    #[error(transparent)]
    Read(#[from] ReadError),
    #[error("the scenario attached to {} is not valid", path.display())]
    Scenario {
        path: std::path::PathBuf,
        #[source]
        source: ScenarioError,
    },
    #[error("cannot build the controllers")]
    Controller(#[from] BuildError),
    #[error("{}: its agents {given:?} are not the recorded ones {recorded:?}", path.display())]
    OtherSwarm {
        path: std::path::PathBuf,
        recorded: Vec<u32>,
        given: Vec<u32>,
    },
    #[error("--agent {0}: the recorded swarm has no such agent")]
    UnknownAgent(u32),
    #[error("message on {topic} names agent {id}, which the recorded swarm does not have")]
    StrangeAgent { topic: &'static str, id: u32 },
}

/// The first difference found.
#[derive(Clone, Debug, PartialEq)]
pub struct Divergence {
    /// What was compared: `command`, `state` or `measurement`.
    pub what: &'static str,
    /// The tick of the measurement answered (commands) or of the state.
    pub tick: u64,
    pub t: f64,
    pub agent: u32,
    pub field: String,
    pub recorded: String,
    pub replayed: String,
}

impl std::fmt::Display for Divergence {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} of agent {} at tick {} (t = {:.3} s), field {}: recorded {}, replayed {}",
            self.what, self.agent, self.tick, self.t, self.field, self.recorded, self.replayed
        )
    }
}

/// Commands that could not be replayed, and why (each reason once per agent and stretch).
#[derive(Clone, Debug, PartialEq)]
pub struct Gap {
    pub agent: u32,
    pub tick: u64,
    pub reason: String,
    /// Commands skipped for it until a fresh controller (sequence 1) answered again.
    pub commands: u64,
}

#[derive(Debug, Default)]
pub struct ReplayOutcome {
    /// Commands compared bit for bit.
    pub compared: u64,
    /// Agents with at least one compared command.
    pub agents: usize,
    /// Controller steps run (compared or stepped through before `from`).
    pub steps: u64,
    pub first_tick: Option<u64>,
    pub last_tick: Option<u64>,
    pub gaps: Vec<Gap>,
    pub divergence: Option<Divergence>,
    /// `--world`: states and measurements compared.
    pub states_compared: u64,
    pub measurements_compared: u64,
    pub elapsed: Duration,
}

struct AgentReplay {
    controller: Option<Box<dyn Controller>>,
    last_sequence: u64,
    pending: VecDeque<Measurement>,
    compared: u64,
}

struct Replayer<'f> {
    scenario: Scenario,
    dt: f64,
    factory: &'f dyn ControllerFactory,
    agents: Vec<AgentReplay>,
    only: Option<usize>,
    opts: ReplayOptions,
    out: ReplayOutcome,
    world: Option<WorldReplay>,
}

/// Replays the recording in `folder` (or the file itself) with the paper's controllers.
pub fn replay(folder: &Path, opts: &ReplayOptions) -> Result<ReplayOutcome, ReplayError> {
    replay_with(folder, opts, &PaperControllers)
}

/// Replays the recording in `folder` (or the file itself), building the controllers with
/// `factory` (null ones when the run recorded used null controllers).
pub fn replay_with(
    folder: &Path,
    opts: &ReplayOptions,
    factory: &dyn ControllerFactory,
) -> Result<ReplayOutcome, ReplayError> {
    let path = if folder.is_dir() {
        folder.join(RECORDING_FILE)
    } else {
        folder.to_path_buf()
    };
    let started = Instant::now();
    let recording = Recording::open(&path)?;
    let scenario = match &opts.scenario {
        Some(other) => {
            let s = swarm_runtime::files::read_scenario(other).map_err(|source| {
                ReplayError::Scenario {
                    path: other.clone(),
                    source,
                }
            })?;
            let text = recording.attachment("scenario.toml")?;
            let recorded = recorded_scenario(&path, &text)?;
            if s.ids() != recorded.ids() {
                return Err(ReplayError::OtherSwarm {
                    path: other.clone(),
                    recorded: recorded.ids(),
                    given: s.ids(),
                });
            }
            s
        }
        None => recorded_scenario(&path, &recording.attachment("scenario.toml")?)?,
    };
    // A run of the null controller (runtime overhead only) says so in its report.
    let null_controller = recording
        .attachment("report.json")
        .ok()
        .and_then(|r| serde_json::from_slice::<serde_json::Value>(&r).ok())
        .is_some_and(|r| r["runtime"]["null_controller"] == true);
    let only = match opts.agent {
        Some(id) => Some(scenario.index_of(id).ok_or(ReplayError::UnknownAgent(id))?),
        None => None,
    };
    let n = scenario.agents.len();
    let mut r = Replayer {
        dt: scenario.simulation.dt,
        world: opts.world.then(|| WorldReplay::new(&scenario)),
        scenario,
        factory: if null_controller {
            &NullControllers
        } else {
            factory
        },
        agents: (0..n)
            .map(|_| AgentReplay {
                controller: None,
                last_sequence: 0,
                pending: VecDeque::new(),
                compared: 0,
            })
            .collect(),
        only,
        opts: opts.clone(),
        out: ReplayOutcome::default(),
    };
    let period_ns = r.scenario.period_ns().max(1);
    let mut last_tick: Option<u64> = None;
    for entry in recording.messages()? {
        let entry = entry?;
        let tick = entry.log_time / period_ns;
        if let Some(last) = last_tick.filter(|&last| tick > last + 1) {
            r.skipped(last + 1, tick - 1);
        }
        last_tick = Some(tick);
        r.take(entry.message)?;
        if r.out.divergence.is_some() {
            break;
        }
    }
    r.out.agents = r.agents.iter().filter(|a| a.compared > 0).count();
    if let Some(w) = r.world {
        r.out.states_compared = w.states_compared;
        r.out.measurements_compared = w.measurements_compared;
        if r.out.divergence.is_none() {
            r.out.divergence = w.divergence;
        }
    }
    r.out.elapsed = started.elapsed();
    Ok(r.out)
}

fn recorded_scenario(path: &Path, text: &[u8]) -> Result<Scenario, ReplayError> {
    Scenario::from_toml(&String::from_utf8_lossy(text), "scenario.toml").map_err(|source| {
        ReplayError::Scenario {
            path: path.to_path_buf(),
            source,
        }
    })
}

impl Replayer<'_> {
    fn index(&self, topic: &'static str, id: u32) -> Result<usize, ReplayError> {
        self.scenario
            .index_of(id)
            .ok_or(ReplayError::StrangeAgent { topic, id })
    }

    fn take(&mut self, message: Recorded) -> Result<(), ReplayError> {
        match message {
            Recorded::Measurement(m) => {
                let i = self.index("measurements", m.agent_id)?;
                if let Some(w) = self.world.as_mut() {
                    w.measurement(i, &m);
                }
                if self.only.is_none_or(|o| o == i) {
                    let pending = &mut self.agents[i].pending;
                    if pending.len() == MAX_PENDING {
                        pending.pop_front();
                    }
                    pending.push_back(*m);
                }
            }
            Recorded::Command(c) => {
                let i = self.index("commands", c.agent_id)?;
                if self.only.is_none_or(|o| o == i) {
                    self.command(i, &c)?;
                }
            }
            Recorded::Tick(t) => {
                if let Some(w) = self.world.as_mut() {
                    w.tick(&t);
                }
            }
            Recorded::State(s) => {
                if let Some(w) = self.world.as_mut() {
                    w.state(&s);
                }
            }
        }
        Ok(())
    }

    /// Ticks `first..=last` are not in the recording (between two black-box windows): every
    /// controller's state is unknown after them.
    fn skipped(&mut self, first: u64, last: u64) {
        for i in 0..self.agents.len() {
            if self.agents[i].controller.is_none() {
                continue;
            }
            let reason = format!(
                "ticks {first}..={last} are not in the recording (a black box keeps only the \
                 windows around faults): its state after them is not recorded"
            );
            self.gap(i, last + 1, reason);
            if let Some(g) = self.out.gaps.last_mut() {
                g.commands = 0;
            }
        }
    }

    fn gap(&mut self, i: usize, tick: u64, reason: String) {
        let agent = self.scenario.agents[i].id;
        self.agents[i].controller = None;
        self.out.gaps.push(Gap {
            agent,
            tick,
            reason,
            commands: 1,
        });
    }

    fn command(&mut self, i: usize, r: &CommandRecord) -> Result<(), ReplayError> {
        let c = &r.command;
        let a = &mut self.agents[i];
        let expected = a.last_sequence + 1;
        a.last_sequence = c.sequence;
        if c.sequence == 1 {
            a.controller = Some(self.factory.build(&self.scenario, i)?);
        } else if a.controller.is_none() {
            let id = self.scenario.agents[i].id;
            match self.out.gaps.iter_mut().rev().find(|g| g.agent == id) {
                Some(g) => g.commands += 1,
                None => self.gap(
                    i,
                    c.tick,
                    "the recording starts after this controller's first step: its state is \
                     not recorded"
                        .into(),
                ),
            }
            return Ok(());
        } else if c.sequence != expected {
            let reason = if c.sequence > expected {
                format!(
                    "commands {expected}..{} of this controller never reached physics",
                    c.sequence - 1
                )
            } else {
                format!("the command sequence went back to {}", c.sequence)
            };
            self.gap(i, c.tick, reason);
            return Ok(());
        }
        let a = &mut self.agents[i];
        while a.pending.front().is_some_and(|m| m.tick < c.tick) {
            a.pending.pop_front();
        }
        let Some(m) = a.pending.front().filter(|m| m.tick == c.tick).copied() else {
            self.gap(
                i,
                c.tick,
                format!("the measurement of tick {} is not in the recording", c.tick),
            );
            return Ok(());
        };
        let Some(controller) = a.controller.as_mut() else {
            return Ok(());
        };
        let mut replayed = Command::default();
        controller.step(&m, &mut replayed);
        self.out.steps += 1;
        let t = c.tick as f64 * self.dt;
        let within = self.opts.from.is_none_or(|f| t >= f) && self.opts.to.is_none_or(|to| t <= to);
        if !within {
            return Ok(());
        }
        a.compared += 1;
        self.out.compared += 1;
        self.out.first_tick.get_or_insert(c.tick);
        self.out.last_tick = Some(c.tick);
        if let Some((field, recorded, replayed)) = first_difference(c, &replayed) {
            self.out.divergence = Some(Divergence {
                what: "command",
                tick: c.tick,
                t,
                agent: self.scenario.agents[i].id,
                field,
                recorded,
                replayed,
            });
        }
        Ok(())
    }
}

/// The first field the controller computes that differs, bit for bit. The runtime's own fields
/// (`sequence` and the timestamps, set by the agent process) are not the controller's.
fn first_difference(recorded: &Command, replayed: &Command) -> Option<(String, String, String)> {
    let (a, b) = (recorded, replayed);
    let (da, db) = (&a.diagnostics, &b.diagnostics);
    let ints: [(&str, u64, u64); 2] = [
        (
            "format_version",
            a.format_version.into(),
            b.format_version.into(),
        ),
        ("agent_id", a.agent_id.into(), b.agent_id.into()),
    ];
    for (field, x, y) in ints {
        if x != y {
            return Some((field.into(), x.to_string(), y.to_string()));
        }
    }
    if a.tick != b.tick {
        return Some(("tick".into(), a.tick.to_string(), b.tick.to_string()));
    }
    let floats = [
        ("input[0]", a.input[0], b.input[0]),
        ("input[1]", a.input[1], b.input[1]),
        ("diagnostics.target[0]", da.target[0], db.target[0]),
        ("diagnostics.target[1]", da.target[1], db.target[1]),
        (
            "diagnostics.nominal_input[0]",
            da.nominal_input[0],
            db.nominal_input[0],
        ),
        (
            "diagnostics.nominal_input[1]",
            da.nominal_input[1],
            db.nominal_input[1],
        ),
        ("diagnostics.barrier", da.barrier, db.barrier),
    ];
    for (field, x, y) in floats {
        if x.to_bits() != y.to_bits() {
            return Some((field.into(), format!("{x:e}"), format!("{y:e}")));
        }
    }
    let bytes = [
        ("diagnostics.mode", da.mode as u8, db.mode as u8),
        (
            "diagnostics.cbf_phase",
            da.cbf_phase as u8,
            db.cbf_phase as u8,
        ),
        ("diagnostics.qp_solved", da.qp_solved, db.qp_solved),
        ("diagnostics.qp_active", da.qp_active, db.qp_active),
        ("diagnostics.degenerate", da.degenerate, db.degenerate),
        (
            "diagnostics.stale_references",
            da.stale_references,
            db.stale_references,
        ),
        (
            "diagnostics.target_fallback",
            da.target_fallback,
            db.target_fallback,
        ),
        (
            "diagnostics.qp_status",
            da.qp_status as u8,
            db.qp_status as u8,
        ),
        (
            "diagnostics.safety_constraints",
            da.safety_constraints,
            db.safety_constraints,
        ),
        (
            "diagnostics.reach_relaxed",
            da.reach_relaxed,
            db.reach_relaxed,
        ),
        (
            "diagnostics.safety_braked",
            da.safety_braked,
            db.safety_braked,
        ),
    ];
    for (field, x, y) in bytes {
        if x != y {
            return Some((field.into(), x.to_string(), y.to_string()));
        }
    }
    None
}
