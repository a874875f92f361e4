//! The recording's own topics: their ROS 1 message definitions (the MCAP schemas, `ros1msg`)
//! and their encoding from, and decoding to, the runtime's types. `docs/RECORDING.md` lists
//! them with their channels.

use crate::wire::{DecodeError, Decoder, Encoder};
use swarm_model::messages::{
    CbfPhase, Command, Diagnostics, Measurement, Mode, NeighbourMeasurement, QpStatus,
    MAX_NEIGHBOURS, MAX_OBSTACLES,
};
use swarm_model::Vec3;
use swarm_world::dynamics::BodyState;
use swarm_world::{Applied, Frame, Offer, Rejection};

/// Each agent's measurement, every tick it was sensed.
pub const MEASUREMENT_TOPIC: &str = "/swarm/measurement";
/// Every command physics received, with what it made of it.
pub const COMMAND_TOPIC: &str = "/swarm/command";
/// Each tick as physics settled it: which input every agent got.
pub const TICK_TOPIC: &str = "/physics/tick";
/// The true state of every body, at the record period and at the end.
pub const STATE_TOPIC: &str = "/physics/state";

pub const MEASUREMENT_SCHEMA: (&str, &str) = (
    "swarm/Measurement",
    "# What one agent sensed on one tick: only the neighbours in range are stored.
uint32 agent_id
uint64 tick
float64 time
uint64 release_ns
uint64 published_ns
float64[3] own_velocity
float64 own_heading
float64 own_speed
float64[3] own_position
uint8 has_own_position
uint32 neighbours_dropped
swarm/Neighbour[] neighbours
# the nearest point of each obstacle in range, relative to the agent, nearest first
float64[] obstacles
================================================================================
MSG: swarm/Neighbour
uint32 id
float64[3] relative_position
float64[3] relative_velocity
float64[3] last_input
",
);

pub const COMMAND_SCHEMA: (&str, &str) = (
    "swarm/Command",
    "# One command as physics received it on tick `tick`, and its verdict.
uint32 agent_id
uint64 tick
uint64 received_ns
# 0 accepted; 1 wrong-format, 2 wrong-agent, 3 not-finite, 4 out-of-bounds, 5 duplicate,
# 6 future-tick, 7 stale
uint8 verdict
# The command as sent
uint32 format_version
uint32 command_agent_id
uint64 command_tick
uint64 sequence
float64[3] input
uint64 measurement_published_ns
uint64 woke_ns
uint64 sent_ns
float64[3] target
float64[3] nominal_input
float64 barrier
# 0 bearing, 1 rigidity, 2 leader
uint8 mode
# 0 pending, 1 active, 2 reached
uint8 cbf_phase
uint8 qp_solved
uint8 qp_active
uint8 degenerate
uint8 stale_references
uint8 target_fallback
# 0 not run, 1 optimal, 2 not converged, 3 data rejected, 4 infeasible in bounds
uint8 qp_status
# robot-robot barrier half-spaces in the QP; reach-CBF relaxed for safety; braked
uint8 safety_constraints
uint8 reach_relaxed
uint8 safety_braked
",
);

pub const TICK_SCHEMA: (&str, &str) = (
    "swarm/Tick",
    "# One tick as physics settled it.
uint64 tick
float64 time
uint8 coasted
uint64 release_ns
uint64 tick_latency_ns
uint32 misses
uint32 commands_not_recorded
swarm/AppliedInput[] agents
================================================================================
MSG: swarm/AppliedInput
uint32 agent_id
# 0 fresh, 1 held, 2 braked, 3 ramp, 4 coasted
uint8 applied
float64[3] input
uint64 control_loop_ns
",
);

pub const STATE_SCHEMA: (&str, &str) = (
    "swarm/State",
    "# The true state of every body.
uint64 tick
float64 time
uint8 final
swarm/Body[] bodies
================================================================================
MSG: swarm/Body
uint32 agent_id
# 0 double integrator: motion = velocity (m/s); 1 differential drive: motion = (speed, heading, 0)
uint8 model
float64[3] position
float64[3] motion
",
);

const NEIGHBOUR_BYTES: usize = 4 + 9 * 8;
const APPLIED_BYTES: usize = 4 + 1 + 24 + 8;
const BODY_BYTES: usize = 4 + 1 + 48;

pub fn encode_measurement(m: &Measurement, enc: &mut Encoder<'_>) {
    enc.u32(m.agent_id)
        .u64(m.tick)
        .f64(m.time)
        .u64(m.release_ns)
        .u64(m.published_ns)
        .f64x3(m.own_velocity)
        .f64(m.own_heading)
        .f64(m.own_speed)
        .f64x3(m.own_position)
        .u8(m.has_own_position as u8)
        .u32(m.neighbours_dropped)
        .count(m.neighbours().len());
    for n in m.neighbours() {
        enc.u32(n.id)
            .f64x3(n.relative_position)
            .f64x3(n.relative_velocity)
            .f64x3(n.last_input);
    }
    let obstacles = &m.obstacles[..(m.obstacle_count as usize).min(MAX_OBSTACLES)];
    enc.count(3 * obstacles.len());
    for &o in obstacles {
        enc.f64x3(o);
    }
}

/// The wire measurement back, as the agent received it (unused neighbour slots zeroed).
pub fn decode_measurement(bytes: &[u8]) -> Result<Measurement, DecodeError> {
    let mut d = Decoder::new(bytes);
    let mut m = Measurement {
        agent_id: d.u32("agent_id")?,
        tick: d.u64("tick")?,
        time: d.f64("time")?,
        release_ns: d.u64("release_ns")?,
        published_ns: d.u64("published_ns")?,
        own_velocity: d.f64x3("own_velocity")?,
        own_heading: d.f64("own_heading")?,
        own_speed: d.f64("own_speed")?,
        own_position: d.f64x3("own_position")?,
        has_own_position: u32::from(d.u8("has_own_position")?),
        neighbours_dropped: d.u32("neighbours_dropped")?,
        ..Measurement::default()
    };
    let at = d.offset();
    let count = d.count("neighbours", NEIGHBOUR_BYTES)?;
    if count > MAX_NEIGHBOURS {
        return Err(DecodeError::BadValue {
            what: "neighbours (more than a measurement holds)",
            at,
            value: count as u64,
        });
    }
    for slot in m.neighbours.iter_mut().take(count) {
        *slot = NeighbourMeasurement {
            id: d.u32("neighbour id")?,
            _reserved: 0,
            relative_position: d.f64x3("relative_position")?,
            relative_velocity: d.f64x3("relative_velocity")?,
            last_input: d.f64x3("last_input")?,
        };
    }
    m.neighbour_count = count as u32;
    let at = d.offset();
    let values = d.count("obstacles", 8)?;
    if values % 3 != 0 || values / 3 > MAX_OBSTACLES {
        return Err(DecodeError::BadValue {
            what: "obstacles (not whole points, or more than a measurement holds)",
            at,
            value: values as u64,
        });
    }
    for slot in m.obstacles.iter_mut().take(values / 3) {
        *slot = d.f64x3("obstacle")?;
    }
    m.obstacle_count = (values / 3) as u32;
    d.finish()?;
    Ok(m)
}

/// A received command as recorded.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CommandRecord {
    /// The agent whose port it came in on.
    pub agent_id: u32,
    /// Physics's tick when it was received (the command's own tick is inside).
    pub tick: u64,
    pub received_ns: u64,
    pub verdict: Result<(), Rejection>,
    pub command: Command,
}

pub fn encode_offer(agent_id: u32, tick: u64, offer: &Offer, enc: &mut Encoder<'_>) {
    let c = &offer.command;
    let d = &c.diagnostics;
    enc.u32(agent_id)
        .u64(tick)
        .u64(offer.received_ns)
        .u8(offer.verdict.err().map_or(0, Rejection::code))
        .u32(c.format_version)
        .u32(c.agent_id)
        .u64(c.tick)
        .u64(c.sequence)
        .f64x3(c.input)
        .u64(c.measurement_published_ns)
        .u64(c.woke_ns)
        .u64(c.sent_ns)
        .f64x3(d.target)
        .f64x3(d.nominal_input)
        .f64(d.barrier)
        .u8(d.mode as u8)
        .u8(d.cbf_phase as u8)
        .u8(d.qp_solved)
        .u8(d.qp_active)
        .u8(d.degenerate)
        .u8(d.stale_references)
        .u8(d.target_fallback)
        .u8(d.qp_status as u8)
        .u8(d.safety_constraints)
        .u8(d.reach_relaxed)
        .u8(d.safety_braked);
}

pub fn decode_command(bytes: &[u8]) -> Result<CommandRecord, DecodeError> {
    let mut d = Decoder::new(bytes);
    let agent_id = d.u32("agent_id")?;
    let tick = d.u64("tick")?;
    let received_ns = d.u64("received_ns")?;
    let verdict = match d.enumerated("verdict", |v| Rejection::from_code(v).ok())? {
        None => Ok(()),
        Some(why) => Err(why),
    };
    let command = Command {
        format_version: d.u32("format_version")?,
        agent_id: d.u32("command_agent_id")?,
        tick: d.u64("command_tick")?,
        sequence: d.u64("sequence")?,
        input: d.f64x3("input")?,
        measurement_published_ns: d.u64("measurement_published_ns")?,
        woke_ns: d.u64("woke_ns")?,
        sent_ns: d.u64("sent_ns")?,
        diagnostics: Diagnostics {
            target: d.f64x3("target")?,
            nominal_input: d.f64x3("nominal_input")?,
            barrier: d.f64("barrier")?,
            mode: d.enumerated("mode", mode_from)?,
            cbf_phase: d.enumerated("cbf_phase", cbf_phase_from)?,
            qp_solved: d.u8("qp_solved")?,
            qp_active: d.u8("qp_active")?,
            degenerate: d.u8("degenerate")?,
            stale_references: d.u8("stale_references")?,
            target_fallback: d.u8("target_fallback")?,
            qp_status: d.enumerated("qp_status", qp_status_from)?,
            safety_constraints: d.u8("safety_constraints")?,
            reach_relaxed: d.u8("reach_relaxed")?,
            safety_braked: d.u8("safety_braked")?,
        },
    };
    d.finish()?;
    Ok(CommandRecord {
        agent_id,
        tick,
        received_ns,
        verdict,
        command,
    })
}

pub fn mode_from(v: u8) -> Option<Mode> {
    [Mode::Bearing, Mode::Rigidity, Mode::Leader]
        .get(usize::from(v))
        .copied()
}

fn cbf_phase_from(v: u8) -> Option<CbfPhase> {
    [CbfPhase::Pending, CbfPhase::Active, CbfPhase::Reached]
        .get(usize::from(v))
        .copied()
}

fn qp_status_from(v: u8) -> Option<QpStatus> {
    [
        QpStatus::NotRun,
        QpStatus::Optimal,
        QpStatus::NotConverged,
        QpStatus::DataRejected,
        QpStatus::InfeasibleInBounds,
    ]
    .get(usize::from(v))
    .copied()
}

/// One agent's input on a recorded tick.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AppliedInput {
    pub agent_id: u32,
    pub applied: Applied,
    pub input: Vec3,
    pub control_loop_ns: u64,
}

/// A recorded tick.
#[derive(Clone, Debug, PartialEq)]
pub struct TickRecord {
    pub tick: u64,
    pub time: f64,
    pub coasted: bool,
    pub release_ns: u64,
    pub tick_latency_ns: u64,
    pub misses: u32,
    /// Commands received this tick that the frame had no room for.
    pub commands_not_recorded: u32,
    pub agents: Vec<AppliedInput>,
}

pub fn encode_tick(frame: &Frame, ids: &[u32], enc: &mut Encoder<'_>) {
    let t = &frame.timing;
    enc.u64(frame.tick)
        .f64(frame.time)
        .u8(u8::from(t.coasted))
        .u64(t.release_ns)
        .u64(t.tick_latency_ns)
        .u32(t.misses)
        .u32(frame.offers.overflowed)
        .count(ids.len());
    for (i, &id) in ids.iter().enumerate() {
        enc.u32(id)
            .u8(frame.applied[i] as u8)
            .f64x3(frame.inputs[i].into())
            .u64(t.control_loop_ns[i]);
    }
}

pub fn decode_tick(bytes: &[u8]) -> Result<TickRecord, DecodeError> {
    let mut d = Decoder::new(bytes);
    let mut r = TickRecord {
        tick: d.u64("tick")?,
        time: d.f64("time")?,
        coasted: d.u8("coasted")? != 0,
        release_ns: d.u64("release_ns")?,
        tick_latency_ns: d.u64("tick_latency_ns")?,
        misses: d.u32("misses")?,
        commands_not_recorded: d.u32("commands_not_recorded")?,
        agents: Vec::new(),
    };
    let n = d.count("agents", APPLIED_BYTES)?;
    r.agents.reserve(n);
    for _ in 0..n {
        r.agents.push(AppliedInput {
            agent_id: d.u32("agent_id")?,
            applied: d.enumerated("applied", Applied::from_u8)?,
            input: Vec3::from(d.f64x3("input")?),
            control_loop_ns: d.u64("control_loop_ns")?,
        });
    }
    d.finish()?;
    Ok(r)
}

/// A recorded true state.
#[derive(Clone, Debug, PartialEq)]
pub struct StateRecord {
    pub tick: u64,
    pub time: f64,
    pub is_final: bool,
    pub bodies: Vec<(u32, BodyState)>,
}

pub fn encode_state(frame: &Frame, ids: &[u32], enc: &mut Encoder<'_>) {
    enc.u64(frame.tick)
        .f64(frame.time)
        .u8(u8::from(frame.is_final))
        .count(ids.len());
    for (&id, body) in ids.iter().zip(&frame.bodies) {
        enc.u32(id);
        match *body {
            BodyState::DoubleIntegrator { position, velocity } => {
                enc.u8(0).f64x3(position.into()).f64x3(velocity.into())
            }
            BodyState::DifferentialDrive {
                position,
                speed,
                heading,
            } => enc
                .u8(1)
                .f64x3(position.into())
                .f64x3([speed, heading, 0.0]),
        };
    }
}

pub fn decode_state(bytes: &[u8]) -> Result<StateRecord, DecodeError> {
    let mut d = Decoder::new(bytes);
    let mut r = StateRecord {
        tick: d.u64("tick")?,
        time: d.f64("time")?,
        is_final: d.u8("final")? != 0,
        bodies: Vec::new(),
    };
    let n = d.count("bodies", BODY_BYTES)?;
    r.bodies.reserve(n);
    for _ in 0..n {
        let id = d.u32("agent_id")?;
        let model = d.enumerated("model", |m| (m < 2).then_some(m))?;
        let position = Vec3::from(d.f64x3("position")?);
        let [a, b, c] = d.f64x3("motion")?;
        let body = match model {
            0 => BodyState::DoubleIntegrator {
                position,
                velocity: Vec3::new(a, b, c),
            },
            _ => BodyState::DifferentialDrive {
                position,
                speed: a,
                heading: b,
            },
        };
        r.bodies.push((id, body));
    }
    d.finish()?;
    Ok(r)
}

#[cfg(test)]
mod tests {
    use super::*;
    use swarm_model::Scenario;
    use swarm_world::World;

    #[test]
    fn a_measurement_reads_back_bit_for_bit_with_only_its_neighbours_stored() {
        let s = Scenario::from_toml(swarm_model::DEFAULT_SCENARIO, "t").unwrap();
        let w = World::new(&s);
        let mut m = Measurement::default();
        w.sense(3, &mut m);
        m.release_ns = 17;
        m.published_ns = 99;
        m.obstacle_count = 2;
        m.obstacles[..2].copy_from_slice(&[[0.5, -0.25, 0.0], [1.0 / 3.0, 2.0, -0.0]]);
        let mut buf = Vec::new();
        encode_measurement(&m, &mut Encoder::new(&mut buf));
        // The fixed fields and the two counts, the neighbours in range, the obstacles.
        assert_eq!(
            buf.len(),
            113 + NEIGHBOUR_BYTES * m.neighbours().len() + 2 * 24
        );
        assert!(buf.len() < std::mem::size_of::<Measurement>() / 4);
        assert_eq!(decode_measurement(&buf).unwrap(), m);
        let cut = decode_measurement(&buf[..buf.len() - 3]);
        assert!(matches!(cut, Err(DecodeError::Truncated { .. })), "{cut:?}");
    }

    #[test]
    fn a_command_reads_back_with_its_verdict_and_a_bad_enum_is_named() {
        let mut command = Command {
            format_version: 3,
            agent_id: 4,
            tick: 11,
            sequence: 12,
            input: [0.25, -1.5, 0.5],
            sent_ns: 5,
            ..Command::default()
        };
        command.diagnostics.mode = Mode::Rigidity;
        command.diagnostics.qp_status = QpStatus::InfeasibleInBounds;
        command.diagnostics.barrier = -0.125;
        let offer = Offer {
            agent: 2,
            received_ns: 77,
            verdict: Err(Rejection::Stale),
            command,
        };
        let mut buf = Vec::new();
        encode_offer(4, 12, &offer, &mut Encoder::new(&mut buf));
        let r = decode_command(&buf).unwrap();
        assert_eq!(r.command, command);
        assert_eq!((r.agent_id, r.tick, r.received_ns), (4, 12, 77));
        assert_eq!(r.verdict, Err(Rejection::Stale));
        // The mode byte is the eleventh from the end.
        let at = buf.len() - 11;
        buf[at] = 9;
        assert!(matches!(
            decode_command(&buf),
            Err(DecodeError::BadValue { what: "mode", .. })
        ));
    }

    #[test]
    fn ticks_and_states_read_back() {
        let s = Scenario::from_toml(swarm_model::DEFAULT_SCENARIO, "t").unwrap();
        let n = s.agents.len();
        let mut frame = Frame::new(n);
        frame.tick = 40;
        frame.time = 0.04;
        frame.applied[1] = Applied::Braked;
        frame.inputs[1] = Vec3::new(-0.5, 0.0, 0.0);
        frame.timing.control_loop_ns[0] = 123_456;
        frame.bodies = World::new(&s).bodies().to_vec();
        let ids = s.ids();
        let mut buf = Vec::new();
        encode_tick(&frame, &ids, &mut Encoder::new(&mut buf));
        let t = decode_tick(&buf).unwrap();
        assert_eq!(t.agents.len(), n);
        assert_eq!(t.agents[1].applied, Applied::Braked);
        assert_eq!(t.agents[1].input, Vec3::new(-0.5, 0.0, 0.0));
        assert_eq!(t.agents[0].control_loop_ns, 123_456);
        encode_state(&frame, &ids, &mut Encoder::new(&mut buf));
        let st = decode_state(&buf).unwrap();
        let bodies: Vec<BodyState> = st.bodies.iter().map(|b| b.1).collect();
        assert_eq!(bodies, frame.bodies);
    }
}
