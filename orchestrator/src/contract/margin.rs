//! The sensing margin a run's latency needs, per follower (`report.json` `runtime.margin`).

use swarm_model::scenario::Actuation;

use serde::{Deserialize, Serialize};

/// One follower's need.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AgentMargin {
    pub id: u32,
    /// `iceoryx2` (local) or `zenoh` (remote).
    pub transport: String,
    /// The largest rate at which one of its reference links changed length (m/s).
    pub max_reference_speed: f64,
    /// Control-loop latency of its accepted commands (s), at each quantile.
    pub latency_s: [f64; 3],
    /// How stale the command in force was, over every tick, misses included (s).
    pub staleness_s: [f64; 3],
    /// Missed ticks counted in `staleness_s`, and the longest run of them.
    pub missed_ticks: u64,
    pub longest_miss_run: u64,
    /// The distance a reference link can open over that staleness (m).
    pub need_m: [f64; 3],
}

/// The run's margin check.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MarginReport {
    pub delta_safe: f64,
    pub lambda: f64,
    pub actuation: Actuation,
    pub period_s: f64,
    /// Names of the quantiles of `latency_s` and `need_m`.
    pub quantiles: [String; 3],
    pub agents: Vec<AgentMargin>,
    /// Followers whose need exceeds `delta_safe`, at each quantile.
    pub exceeded: [Vec<u32>; 3],
    /// With `[safety]`: what the collision barrier's margin must absorb.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub collision: Option<CollisionMargin>,
}

/// The distance a stale command can cost the collision barrier: over a staleness `tau` two
/// robots close by at most `v tau + a tau^2` beyond what the barrier planned (`v` the fastest
/// closing seen, `a` the largest acceleration one robot's limit allows, each robot's input
/// off by up to it), a robot on an obstacle by `v tau + a tau^2 / 2`; against the barrier's
/// margin beyond the radius (`safety.margin`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CollisionMargin {
    /// `safety.margin` (m).
    pub margin_m: f64,
    /// The fastest closing of two robots, and of a robot on an obstacle (m/s).
    pub max_closing_speed: f64,
    pub max_obstacle_closing_speed: f64,
    /// The largest acceleration any robot's limit allows (m/s^2); none without bounds, and
    /// then the need is the speed term alone.
    pub max_accel: Option<f64>,
    /// The stalest command of any robot at each quantile (s).
    pub staleness_s: [f64; 3],
    /// The distance that staleness can cost (m), at each quantile.
    pub need_m: [f64; 3],
    /// Whether the need exceeds the margin, at each quantile.
    pub exceeded: [bool; 3],
}

/// The transport an agent's commands come over.
pub fn transport(remote: &[u32], id: u32) -> &'static str {
    if remote.contains(&id) {
        "zenoh"
    } else {
        "iceoryx2"
    }
}
