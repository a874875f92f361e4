//! The bytes of one batch on the Zenoh link: a header, then each agent's message, field by
//! field, little-endian. Shared memory carries the `#[repr(C)]` messages as they are; a network
//! carries them between builds and machines that need not agree on padding or byte order, so
//! the encoding is spelled out, and a measurement sends only the neighbours it has.
//!
//! A decoded message is the message the sender had, bit for bit: format version, agent id and
//! tick travel unchanged, so physics checks a remote command exactly as a local one.

use swarm_model::messages::{
    CbfPhase, Command, Diagnostics, Measurement, Mode, NeighbourMeasurement, QpStatus,
    MAX_NEIGHBOURS, MAX_OBSTACLES,
};

/// `SWZ` and the link format's version: bumped when the layout below changes.
const MAGIC: [u8; 3] = *b"SWZ";
pub const WIRE_VERSION: u8 = 4;
const HEADER_BYTES: usize = 16;
/// Ids and version (8), tick and three times (32), own state (64: velocity, heading, speed,
/// position), four counts (16). Every vector has three components.
const MEASUREMENT_BYTES: usize = 120;
const NEIGHBOUR_BYTES: usize = 4 + 8 * 9;
const OBSTACLE_BYTES: usize = 8 * 3;
/// Ids and version (8), tick and sequence (16), input (24), three times (24), diagnostics
/// (67: two vectors, the barrier, 11 flags).
const COMMAND_BYTES: usize = 139;

/// What a batch holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum BatchKind {
    Measurements = 1,
    Commands = 2,
}

/// Why bytes from the link are not a batch of ours.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum WireError {
    #[error("{got} bytes end inside the {what}")]
    Truncated { what: &'static str, got: usize },
    #[error("the batch does not start with the swarm link's magic bytes")]
    Magic,
    #[error("link format version {got}, this build speaks version {WIRE_VERSION}")]
    Version { got: u8 },
    #[error("batch kind {got} where {want:?} was expected")]
    Kind { got: u8, want: BatchKind },
    #[error("batch for agent process {got}, this port serves agent process {want}")]
    Host { got: u32, want: u32 },
    #[error("batch of {got} messages, agent process expects {want}")]
    Count { got: u32, want: usize },
    #[error("measurement with {got} neighbours: at most {MAX_NEIGHBOURS} fit")]
    Neighbours { got: u32 },
    #[error("measurement with {got} obstacles: at most {MAX_OBSTACLES} fit")]
    Obstacles { got: u32 },
    #[error("{field} = {value} is no valid value")]
    Enum { field: &'static str, value: u8 },
    #[error("{extra} bytes after the last message")]
    Trailing { extra: usize },
}

struct Writer<'a>(&'a mut Vec<u8>);

impl Writer<'_> {
    fn u8(&mut self, v: u8) {
        self.0.push(v);
    }
    fn u32(&mut self, v: u32) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn u64(&mut self, v: u64) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn f64(&mut self, v: f64) {
        self.u64(v.to_bits());
    }
    fn vector(&mut self, v: [f64; 3]) {
        v.into_iter().for_each(|x| self.f64(x));
    }
}

struct Reader<'a> {
    bytes: &'a [u8],
    at: usize,
    what: &'static str,
}

impl Reader<'_> {
    fn take<const N: usize>(&mut self) -> Result<[u8; N], WireError> {
        let end = self.at + N;
        let chunk = self.bytes.get(self.at..end).ok_or(WireError::Truncated {
            what: self.what,
            got: self.bytes.len(),
        })?;
        self.at = end;
        Ok(chunk.try_into().expect("the slice is N long"))
    }
    fn u8(&mut self) -> Result<u8, WireError> {
        Ok(self.take::<1>()?[0])
    }
    fn u32(&mut self) -> Result<u32, WireError> {
        Ok(u32::from_le_bytes(self.take()?))
    }
    fn u64(&mut self) -> Result<u64, WireError> {
        Ok(u64::from_le_bytes(self.take()?))
    }
    fn f64(&mut self) -> Result<f64, WireError> {
        Ok(f64::from_bits(self.u64()?))
    }
    fn vector(&mut self) -> Result<[f64; 3], WireError> {
        Ok([self.f64()?, self.f64()?, self.f64()?])
    }
}

fn write_header(out: &mut Vec<u8>, kind: BatchKind, process: u32, count: usize) {
    out.clear();
    out.extend_from_slice(&MAGIC);
    let mut w = Writer(out);
    w.u8(WIRE_VERSION);
    w.u8(kind as u8);
    w.0.extend_from_slice(&[0; 3]);
    w.u32(process);
    w.u32(count as u32);
}

/// The agent process a batch is for, read from its header (which port a gateway routes it to).
pub fn batch_host(bytes: &[u8], want: BatchKind) -> Result<u32, WireError> {
    let mut r = Reader {
        bytes,
        at: 0,
        what: "header",
    };
    read_header(&mut r, want).map(|(process, _)| process)
}

fn read_header(r: &mut Reader, want: BatchKind) -> Result<(u32, u32), WireError> {
    if r.take::<3>()? != MAGIC {
        return Err(WireError::Magic);
    }
    let version = r.u8()?;
    if version != WIRE_VERSION {
        return Err(WireError::Version { got: version });
    }
    let kind = r.u8()?;
    if kind != want as u8 {
        return Err(WireError::Kind { got: kind, want });
    }
    r.take::<3>()?;
    let process = r.u32()?;
    let count = r.u32()?;
    Ok((process, count))
}

fn check_header(
    r: &mut Reader,
    want: BatchKind,
    process: u32,
    slots: usize,
) -> Result<(), WireError> {
    let (got_process, count) = read_header(r, want)?;
    if got_process != process {
        return Err(WireError::Host {
            got: got_process,
            want: process,
        });
    }
    if count as usize != slots {
        return Err(WireError::Count {
            got: count,
            want: slots,
        });
    }
    Ok(())
}

/// Encodes agent process `process`'s measurement batch into `out` (cleared first; its capacity is
/// kept, so a long-lived buffer stops allocating once it has seen the largest batch).
pub fn encode_measurements<'a>(
    out: &mut Vec<u8>,
    process: u32,
    batch: impl ExactSizeIterator<Item = &'a Measurement>,
) {
    write_header(out, BatchKind::Measurements, process, batch.len());
    let mut w = Writer(out);
    for m in batch {
        w.u32(m.format_version);
        w.u32(m.agent_id);
        w.u64(m.tick);
        w.f64(m.time);
        w.u64(m.release_ns);
        w.u64(m.published_ns);
        w.vector(m.own_velocity);
        w.f64(m.own_heading);
        w.f64(m.own_speed);
        w.vector(m.own_position);
        w.u32(m.has_own_position);
        w.u32(m.neighbours_dropped);
        let neighbours = m.neighbours();
        w.u32(neighbours.len() as u32);
        for n in neighbours {
            w.u32(n.id);
            w.vector(n.relative_position);
            w.vector(n.relative_velocity);
            w.vector(n.last_input);
        }
        let obstacles = &m.obstacles[..(m.obstacle_count as usize).min(MAX_OBSTACLES)];
        w.u32(obstacles.len() as u32);
        for &o in obstacles {
            w.vector(o);
        }
    }
}

/// Decodes a measurement batch of agent process `process` into `into`, one slot per agent. On an
/// error `into` may be partly written and must not be used.
pub fn decode_measurements<'a>(
    bytes: &[u8],
    process: u32,
    into: impl ExactSizeIterator<Item = &'a mut Measurement>,
) -> Result<(), WireError> {
    let mut r = Reader {
        bytes,
        at: 0,
        what: "measurement batch",
    };
    check_header(&mut r, BatchKind::Measurements, process, into.len())?;
    for m in into {
        m.format_version = r.u32()?;
        m.agent_id = r.u32()?;
        m.tick = r.u64()?;
        m.time = r.f64()?;
        m.release_ns = r.u64()?;
        m.published_ns = r.u64()?;
        m.own_velocity = r.vector()?;
        m.own_heading = r.f64()?;
        m.own_speed = r.f64()?;
        m.own_position = r.vector()?;
        m.has_own_position = r.u32()?;
        m.neighbours_dropped = r.u32()?;
        let count = r.u32()?;
        if count as usize > MAX_NEIGHBOURS {
            return Err(WireError::Neighbours { got: count });
        }
        m.neighbour_count = count;
        for (k, n) in m.neighbours.iter_mut().enumerate() {
            *n = if k < count as usize {
                NeighbourMeasurement {
                    id: r.u32()?,
                    _reserved: 0,
                    relative_position: r.vector()?,
                    relative_velocity: r.vector()?,
                    last_input: r.vector()?,
                }
            } else {
                NeighbourMeasurement::default()
            };
        }
        let obstacles = r.u32()?;
        if obstacles as usize > MAX_OBSTACLES {
            return Err(WireError::Obstacles { got: obstacles });
        }
        m.obstacle_count = obstacles;
        for (k, o) in m.obstacles.iter_mut().enumerate() {
            *o = if k < obstacles as usize {
                r.vector()?
            } else {
                [0.0; 3]
            };
        }
    }
    finish(&r)
}

/// Encodes agent process `process`'s command batch into `out` (cleared first).
pub fn encode_commands<'a>(
    out: &mut Vec<u8>,
    process: u32,
    batch: impl ExactSizeIterator<Item = &'a Command>,
) {
    write_header(out, BatchKind::Commands, process, batch.len());
    let mut w = Writer(out);
    for c in batch {
        w.u32(c.format_version);
        w.u32(c.agent_id);
        w.u64(c.tick);
        w.u64(c.sequence);
        w.vector(c.input);
        w.u64(c.measurement_published_ns);
        w.u64(c.woke_ns);
        w.u64(c.sent_ns);
        let d = &c.diagnostics;
        w.vector(d.target);
        w.vector(d.nominal_input);
        w.f64(d.barrier);
        for flag in [
            d.mode as u8,
            d.cbf_phase as u8,
            d.qp_solved,
            d.qp_active,
            d.degenerate,
            d.stale_references,
            d.target_fallback,
            d.qp_status as u8,
            d.safety_constraints,
            d.reach_relaxed,
            d.safety_braked,
        ] {
            w.u8(flag);
        }
    }
}

fn mode(value: u8) -> Result<Mode, WireError> {
    Ok(match value {
        0 => Mode::Bearing,
        1 => Mode::Rigidity,
        2 => Mode::Leader,
        _ => {
            return Err(WireError::Enum {
                field: "mode",
                value,
            })
        }
    })
}

fn cbf_phase(value: u8) -> Result<CbfPhase, WireError> {
    Ok(match value {
        0 => CbfPhase::Pending,
        1 => CbfPhase::Active,
        2 => CbfPhase::Reached,
        _ => {
            return Err(WireError::Enum {
                field: "cbf_phase",
                value,
            })
        }
    })
}

fn qp_status(value: u8) -> Result<QpStatus, WireError> {
    Ok(match value {
        0 => QpStatus::NotRun,
        1 => QpStatus::Optimal,
        2 => QpStatus::NotConverged,
        3 => QpStatus::DataRejected,
        4 => QpStatus::InfeasibleInBounds,
        _ => {
            return Err(WireError::Enum {
                field: "qp_status",
                value,
            })
        }
    })
}

/// Decodes a command batch of agent process `process` into `into`, one slot per agent.
pub fn decode_commands<'a>(
    bytes: &[u8],
    process: u32,
    into: impl ExactSizeIterator<Item = &'a mut Command>,
) -> Result<(), WireError> {
    let mut r = Reader {
        bytes,
        at: 0,
        what: "command batch",
    };
    check_header(&mut r, BatchKind::Commands, process, into.len())?;
    for c in into {
        c.format_version = r.u32()?;
        c.agent_id = r.u32()?;
        c.tick = r.u64()?;
        c.sequence = r.u64()?;
        c.input = r.vector()?;
        c.measurement_published_ns = r.u64()?;
        c.woke_ns = r.u64()?;
        c.sent_ns = r.u64()?;
        let target = r.vector()?;
        let nominal_input = r.vector()?;
        let barrier = r.f64()?;
        let flags: [u8; 11] = r.take()?;
        c.diagnostics = Diagnostics {
            target,
            nominal_input,
            barrier,
            mode: mode(flags[0])?,
            cbf_phase: cbf_phase(flags[1])?,
            qp_solved: flags[2],
            qp_active: flags[3],
            degenerate: flags[4],
            stale_references: flags[5],
            target_fallback: flags[6],
            qp_status: qp_status(flags[7])?,
            safety_constraints: flags[8],
            reach_relaxed: flags[9],
            safety_braked: flags[10],
        };
    }
    finish(&r)
}

fn finish(r: &Reader) -> Result<(), WireError> {
    match r.bytes.len() - r.at {
        0 => Ok(()),
        extra => Err(WireError::Trailing { extra }),
    }
}

/// The largest batch of `agents` messages either way, for sizing buffers up front.
pub fn max_batch_bytes(agents: usize) -> usize {
    HEADER_BYTES
        + agents
            * (MEASUREMENT_BYTES
                + MAX_NEIGHBOURS * NEIGHBOUR_BYTES
                + MAX_OBSTACLES * OBSTACLE_BYTES)
                .max(COMMAND_BYTES)
}

#[cfg(test)]
mod tests;
