//! What an agent receives and sends each control tick. Plain `#[repr(C)]` data of fixed size
//! (no pointers, no heap), so the same types can travel through shared memory unchanged.
//! Timestamps are nanoseconds of `CLOCK_MONOTONIC`, which every process on the host shares.
//! Every vector has three components whatever the scenario's dimension: a planar run sends
//! `z = 0`, and a planar controller reads the first two.
//! The zero-copy transport wraps these types (`swarm-runtime`'s payloads); nothing here knows it.

/// Raised whenever the layout or meaning of a message changes.
pub const MESSAGE_FORMAT_VERSION: u32 = 5;

/// The tick of a warm-up measurement: before the first release, physics sends a few so that
/// the first real tick does not pay for cold caches, first page faults and first wake-ups of
/// every process (hundreds of microseconds here). An agent answers one without stepping its
/// controller, so nothing of the run's state changes.
pub const WARM_UP_TICK: u64 = u64::MAX;

/// Most neighbours one measurement can carry. Scenarios whose agents could sense more at the
/// start are rejected at load; at run time the nearest ones are kept and the rest counted.
pub const MAX_NEIGHBOURS: usize = 32;
/// Obstacles a measurement holds at most: the nearest in range.
pub const MAX_OBSTACLES: usize = 8;

/// One neighbour within sensing range, seen from the measuring agent (paper Assumption 2).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct NeighbourMeasurement {
    /// The neighbour's agent id (sensing is labelled).
    pub id: u32,
    pub _reserved: u32,
    /// `p_j - p_i` (m).
    pub relative_position: [f64; 3],
    /// `v_j - v_i` (m/s).
    pub relative_velocity: [f64; 3],
    /// The neighbour's last applied input `u_j`.
    pub last_input: [f64; 3],
}

/// Everything an agent knows at one control tick.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Measurement {
    pub format_version: u32,
    pub agent_id: u32,
    /// Control tick this measurement belongs to; the command must answer the same tick.
    pub tick: u64,
    /// Mission time (s) at which the state was sensed.
    pub time: f64,
    /// When this tick was scheduled to start (0 in the in-process simulator).
    pub release_ns: u64,
    /// When physics published this measurement (0 in the in-process simulator).
    pub published_ns: u64,
    /// Own velocity from odometry (m/s).
    pub own_velocity: [f64; 3],
    /// Own heading (rad): the orientation of a differential-drive robot, the direction of
    /// motion of a double integrator.
    pub own_heading: f64,
    /// Own signed forward speed `beta` of a differential-drive robot; `|v|` otherwise.
    pub own_speed: f64,
    /// Absolute position (GPS); only leaders have one, see `has_own_position`.
    pub own_position: [f64; 3],
    /// 1 when `own_position` is valid (leaders), 0 otherwise.
    pub has_own_position: u32,
    /// How many entries of `neighbours` are valid.
    pub neighbour_count: u32,
    /// Neighbours that were in range but did not fit in `neighbours`.
    pub neighbours_dropped: u32,
    /// How many entries of `obstacles` are valid.
    pub obstacle_count: u32,
    pub neighbours: [NeighbourMeasurement; MAX_NEIGHBOURS],
    /// The nearest point of each static obstacle within range, relative to the agent
    /// (`c - p_i`, m), nearest first; past [`MAX_OBSTACLES`] the farther are left out.
    pub obstacles: [[f64; 3]; MAX_OBSTACLES],
}

impl Default for Measurement {
    fn default() -> Self {
        Measurement {
            format_version: MESSAGE_FORMAT_VERSION,
            agent_id: 0,
            tick: 0,
            time: 0.0,
            release_ns: 0,
            published_ns: 0,
            own_velocity: [0.0; 3],
            own_heading: 0.0,
            own_speed: 0.0,
            own_position: [0.0; 3],
            has_own_position: 0,
            neighbour_count: 0,
            neighbours_dropped: 0,
            obstacle_count: 0,
            neighbours: [NeighbourMeasurement::default(); MAX_NEIGHBOURS],
            obstacles: [[0.0; 3]; MAX_OBSTACLES],
        }
    }
}

impl Measurement {
    /// The valid neighbour entries.
    pub fn neighbours(&self) -> &[NeighbourMeasurement] {
        &self.neighbours[..(self.neighbour_count as usize).min(MAX_NEIGHBOURS)]
    }

    /// The entry for neighbour `id`, if it is in range.
    pub fn neighbour(&self, id: u32) -> Option<&NeighbourMeasurement> {
        self.neighbours().iter().find(|n| n.id == id)
    }
}

/// Which target a follower tracks (paper eq. 15).
#[repr(u8)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Mode {
    /// Bearing-guided target: formation tracking.
    #[default]
    Bearing = 0,
    /// Rigidity-critical target: keeping the reference links.
    Rigidity = 1,
    /// Leaders track their plan; they have no formation mode.
    Leader = 2,
}

/// Phase of the reach-CBF constraint within the current interval between switches.
#[repr(u8)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum CbfPhase {
    /// Directions undefined at the interval's start (speed or target distance ~0); the
    /// interval starts at the first tick where both exist.
    #[default]
    Pending = 0,
    /// Steering the velocity towards the target direction (`b < mu`).
    Active = 1,
    /// Target set reached (or nothing to reach): no constraint until the next switch.
    Reached = 2,
}

/// How a follower's QP solve ended this tick.
#[repr(u8)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum QpStatus {
    /// No QP this tick: no constraint was due.
    #[default]
    NotRun = 0,
    /// Solved to the solver's tolerances (the projection is exact).
    Optimal = 1,
    /// The solver stopped without meeting its tolerances (iteration limit, numerical trouble):
    /// the clamped nominal input was applied instead.
    NotConverged = 2,
    /// The solver refused the problem data: the clamped nominal input was applied instead.
    DataRejected = 3,
    /// The input bounds cannot meet the constraint: the bound corner that does most for it was
    /// applied.
    InfeasibleInBounds = 4,
}

/// How the follower's step went, reported with every command.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Diagnostics {
    /// The target `p_T` in the agent's frame (m).
    pub target: [f64; 3],
    /// The nominal input before the QP.
    pub nominal_input: [f64; 3],
    /// Reach-CBF value `b` (0 when no interval is running).
    pub barrier: f64,
    pub mode: Mode,
    pub cbf_phase: CbfPhase,
    /// 1 when a QP was solved this tick.
    pub qp_solved: u8,
    /// 1 when the QP's constraints moved the input away from the nominal one.
    pub qp_active: u8,
    /// 1 when the constraint could not steer (`||K_h|| ~ 0`) or could not be met in the bounds.
    pub degenerate: u8,
    /// Bit k set: reference k is out of range and dead-reckoned.
    pub stale_references: u8,
    /// 1 when the target geometry fell back (apex with `d >= 2 eta`, parallel bearing lines).
    pub target_fallback: u8,
    /// How this tick's QP solve ended (the byte that was reserved up to format version 2).
    pub qp_status: QpStatus,
    /// Robot-robot barrier half-spaces in this tick's QP (saturating at 255).
    pub safety_constraints: u8,
    /// 1 when the reach-CBF half-space was relaxed so that the safety half-spaces hold.
    pub reach_relaxed: u8,
    /// 1 when no input in the limit met the safety half-spaces and the robot braked instead.
    pub safety_braked: u8,
}

/// An agent's answer to one measurement.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Command {
    pub format_version: u32,
    pub agent_id: u32,
    /// The tick of the measurement this command answers.
    pub tick: u64,
    /// Steps this controller instance has taken, from 1 (set by the host, not the controller):
    /// 1 again means a fresh controller (a restart), a jump means commands that never arrived.
    /// Replay needs both to step a fresh controller exactly as the recorded one was.
    pub sequence: u64,
    /// The input `u`: acceleration (double integrator, quadrotor) or (forward acceleration,
    /// turn rate, 0) (differential drive).
    pub input: [f64; 3],
    /// `published_ns` of the measurement answered, echoed so physics can time the loop.
    pub measurement_published_ns: u64,
    /// When the agent woke for this measurement.
    pub woke_ns: u64,
    /// When the agent published this command.
    pub sent_ns: u64,
    pub diagnostics: Diagnostics,
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The wire layout is part of the format: changing a size means a new format version.
    #[test]
    fn message_sizes_are_those_of_format_version_5() {
        assert_eq!(MESSAGE_FORMAT_VERSION, 5);
        assert_eq!(std::mem::size_of::<NeighbourMeasurement>(), 80);
        assert_eq!(std::mem::size_of::<Measurement>(), 2872);
        assert_eq!(std::mem::size_of::<Command>(), 144);
        assert_eq!(std::mem::align_of::<Measurement>(), 8);
    }
}
