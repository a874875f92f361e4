//! The topics Foxglove shows as they are: the swarm as a `foxglove.SceneUpdate` with its
//! sensing and reference links, each agent's state for the Plot and State Transitions panels,
//! the rigidity monitor, and faults as `foxglove.Log`. JSON encoding with the schema names and
//! layouts Foxglove documents; timestamps are `{sec, nsec}` of mission time.

use serde::Serialize;
use serde_json::{json, Value};
use swarm_model::messages::{CbfPhase, Mode, QpStatus};
use swarm_model::plan::Plan;
use swarm_model::{Scenario, SensingRange, Vec3};
use swarm_world::{Applied, Frame};

pub const SCENE_TOPIC: &str = "/foxglove/scene";
pub const RIGIDITY_TOPIC: &str = "/foxglove/rigidity";
pub const LOG_TOPIC: &str = "/foxglove/log";

/// Agent `id`'s state topic.
pub fn agent_state_topic(id: u32) -> String {
    format!("/foxglove/agent/{id}/state")
}

pub const SCENE_SCHEMA: &str = "foxglove.SceneUpdate";
pub const LOG_SCHEMA: &str = "foxglove.Log";
pub const AGENT_STATE_SCHEMA: &str = "swarm.AgentState";
pub const RIGIDITY_SCHEMA: &str = "swarm.Rigidity";

mod obstacles;
mod schemas;

/// JSON Schemas of the topics: Foxglove's own in full, and the runtime's.
pub fn json_schema(name: &str) -> Value {
    let time = schemas::time();
    match name {
        SCENE_SCHEMA => schemas::scene_update(),
        LOG_SCHEMA => schemas::log(),
        AGENT_STATE_SCHEMA => json!({
            "title": AGENT_STATE_SCHEMA, "type": "object",
            "properties": {
                "timestamp": time, "tick": {"type": "integer"}, "id": {"type": "integer"},
                "mode": {"type": "string", "enum": ["bearing", "rigidity", "leader"]},
                "cbf_phase": {"type": "string", "enum": ["pending", "active", "reached"]},
                "barrier": {"type": "number"}, "qp_active": {"type": "boolean"},
                "qp_status": {"type": "string"},
                "safety_constraints": {"type": "integer"},
                "reach_relaxed": {"type": "boolean"}, "safety_braked": {"type": "boolean"},
                "formation_error": {"type": "number", "description": "m"},
                "control_loop_us": {"type": "number"},
                "applied": {"type": "string", "enum": ["fresh", "held", "braked", "ramp", "coasted"]},
                "input": {"type": "array", "items": {"type": "number"}}}}),
        _ => json!({
            "title": RIGIDITY_SCHEMA, "type": "object",
            "properties": {
                "timestamp": time,
                "log10_det_bff": {"type": "number"},
                "min_log10_det_bff": {"type": "number"},
                "rigidity_lost": {"type": "boolean"},
                "sensed_edges": {"type": "integer"}}}),
    }
}

/// Foxglove's `time`: `{sec, nsec}`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Time {
    pub sec: u64,
    pub nsec: u64,
}

/// `{sec, nsec}` of `ns` nanoseconds.
pub fn timestamp(ns: u64) -> Time {
    Time {
        sec: ns / 1_000_000_000,
        nsec: ns % 1_000_000_000,
    }
}

/// Foxglove's log levels.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Level {
    Info = 2,
    Warning = 3,
    Error = 4,
}

/// `foxglove.Log`.
#[derive(Debug, Serialize)]
pub struct Log<'a> {
    pub timestamp: Time,
    pub level: u8,
    pub message: &'a str,
    pub name: &'a str,
    pub file: &'a str,
    pub line: u32,
}

pub fn log<'a>(ns: u64, level: Level, name: &'a str, message: &'a str) -> Log<'a> {
    Log {
        timestamp: timestamp(ns),
        level: level as u8,
        message,
        name,
        file: "",
        line: 0,
    }
}

/// What the scene and the state topics need of the scenario.
pub struct SwarmFacts {
    pub ids: Vec<u32>,
    leaders: Vec<bool>,
    /// Each follower's two reference agents (indices).
    references: Vec<Option<[usize; 2]>>,
    desired: Vec<Vec3>,
    plan: Plan,
    pub range: SensingRange,
    obstacles: Vec<swarm_model::obstacles::Obstacle>,
    planar: bool,
    /// Where a vertical cylinder's drawing ends (m): 2 m above the highest desired position.
    ceiling: f64,
}

impl SwarmFacts {
    pub fn new(scenario: &Scenario) -> SwarmFacts {
        SwarmFacts {
            ids: scenario.ids(),
            leaders: scenario.agents.iter().map(|a| a.is_leader()).collect(),
            references: scenario
                .agents
                .iter()
                .map(|a| a.references.map(|r| r.indices))
                .collect(),
            desired: scenario.desired_positions(),
            plan: scenario.plan,
            range: SensingRange::new(scenario.sensing.lambda),
            obstacles: scenario.obstacles.clone(),
            planar: scenario.dimension == swarm_model::Dimension::Plane,
            ceiling: scenario
                .agents
                .iter()
                .map(|a| a.desired.z)
                .fold(0.0, f64::max)
                + 2.0,
        }
    }

    /// `||p_i - p_i^d(t)||` of a follower, 0 for a leader.
    fn formation_error(&self, i: usize, p: Vec3, t: f64) -> f64 {
        if self.leaders[i] {
            return 0.0;
        }
        (p - self.desired[i] - self.plan.sample(t).offset).norm()
    }
}

#[derive(Clone, Copy, Debug, Serialize)]
pub struct Vector3 {
    x: f64,
    y: f64,
    z: f64,
}

#[derive(Clone, Copy, Debug, Serialize)]
struct Quaternion {
    x: f64,
    y: f64,
    z: f64,
    w: f64,
}

#[derive(Clone, Copy, Debug, Serialize)]
struct Pose {
    position: Vector3,
    orientation: Quaternion,
}

#[derive(Clone, Copy, Debug, Serialize)]
struct Color {
    r: f64,
    g: f64,
    b: f64,
    a: f64,
}

#[derive(Debug, Serialize)]
struct SpherePrimitive {
    pose: Pose,
    size: Vector3,
    color: Color,
}

#[derive(Debug, Serialize)]
struct TextPrimitive {
    pose: Pose,
    billboard: bool,
    font_size: f64,
    scale_invariant: bool,
    color: Color,
    text: String,
}

#[derive(Debug, Serialize)]
struct LinePrimitive {
    /// 2: LINE_LIST (segments 0-1, 2-3, ...).
    #[serde(rename = "type")]
    kind: u8,
    pose: Pose,
    thickness: f64,
    scale_invariant: bool,
    points: Vec<Vector3>,
    color: Color,
    colors: [Color; 0],
    indices: [u32; 0],
}

/// `foxglove.Duration`.
#[derive(Debug, Serialize)]
struct Duration {
    sec: u64,
    nsec: u64,
}

#[derive(Debug, Serialize)]
struct SceneEntity {
    timestamp: Time,
    frame_id: &'static str,
    id: &'static str,
    lifetime: Duration,
    frame_locked: bool,
    metadata: [u8; 0],
    arrows: [u8; 0],
    cubes: Vec<obstacles::CubePrimitive>,
    spheres: Vec<SpherePrimitive>,
    cylinders: Vec<obstacles::CylinderPrimitive>,
    lines: Vec<LinePrimitive>,
    triangles: [u8; 0],
    texts: Vec<TextPrimitive>,
    models: [u8; 0],
}

impl SceneEntity {
    /// Entity `id` at `ns` with nothing in it yet, kept until replaced.
    fn empty(id: &'static str, ns: u64) -> SceneEntity {
        SceneEntity {
            timestamp: timestamp(ns),
            frame_id: "world",
            id,
            lifetime: Duration { sec: 0, nsec: 0 },
            frame_locked: false,
            metadata: [],
            arrows: [],
            cubes: Vec::new(),
            spheres: Vec::new(),
            cylinders: Vec::new(),
            lines: Vec::new(),
            triangles: [],
            texts: Vec::new(),
            models: [],
        }
    }
}

/// `foxglove.SceneUpdate`.
#[derive(Debug, Serialize)]
pub struct SceneUpdate {
    deletions: [u8; 0],
    entities: Vec<SceneEntity>,
}

fn point(p: Vec3) -> Vector3 {
    Vector3 {
        x: p.x,
        y: p.y,
        z: p.z,
    }
}

fn pose(p: Vec3) -> Pose {
    Pose {
        position: point(p),
        orientation: Quaternion {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: 1.0,
        },
    }
}

fn color(r: f64, g: f64, b: f64, a: f64) -> Color {
    Color { r, g, b, a }
}

fn line_list(points: Vec<Vector3>, thickness: f64, color: Color) -> LinePrimitive {
    LinePrimitive {
        kind: 2,
        pose: pose(Vec3::zeros()),
        thickness,
        scale_invariant: true,
        points,
        color,
        colors: [],
        indices: [],
    }
}

/// The swarm at `frame` as the scene entity `swarm`: a sphere per robot (leaders blue,
/// followers orange), sensing links thin grey, reference links green, or red once out of range;
/// `with_obstacles` adds the entity `obstacles` (grey; static, so the recorder sends it once a
/// second rather than with every row).
pub fn scene(
    facts: &SwarmFacts,
    frame: &Frame,
    edges: &[(usize, usize)],
    with_obstacles: bool,
) -> SceneUpdate {
    let ns = (frame.time * 1e9).round() as u64;
    let p = &frame.positions;
    let mut swarm = SceneEntity::empty("swarm", ns);
    swarm.spheres = p
        .iter()
        .enumerate()
        .map(|(i, &q)| SpherePrimitive {
            pose: pose(q),
            size: Vector3 {
                x: 0.12,
                y: 0.12,
                z: 0.12,
            },
            color: if facts.leaders[i] {
                color(0.2, 0.4, 0.9, 1.0)
            } else {
                color(0.95, 0.55, 0.1, 1.0)
            },
        })
        .collect();
    swarm.texts = p
        .iter()
        .enumerate()
        .map(|(i, &q)| TextPrimitive {
            pose: pose(q + Vec3::new(0.08, 0.08, 0.08)),
            billboard: true,
            font_size: 14.0,
            scale_invariant: true,
            color: color(1.0, 1.0, 1.0, 1.0),
            text: facts.ids[i].to_string(),
        })
        .collect();
    let sensing = edges
        .iter()
        .flat_map(|&(i, j)| [point(p[i]), point(p[j])])
        .collect();
    let (mut up, mut broken) = (Vec::new(), Vec::new());
    for (f, refs) in facts.references.iter().enumerate() {
        for &r in refs.iter().flatten() {
            let list = if facts.range.senses(p[f], p[r]) {
                &mut up
            } else {
                &mut broken
            };
            list.extend([point(p[f]), point(p[r])]);
        }
    }
    swarm.lines = vec![
        line_list(sensing, 1.0, color(0.6, 0.6, 0.6, 0.5)),
        line_list(up, 3.0, color(0.1, 0.8, 0.2, 1.0)),
        line_list(broken, 4.0, color(0.95, 0.1, 0.1, 1.0)),
    ];
    let mut entities = vec![swarm];
    if with_obstacles && !facts.obstacles.is_empty() {
        let drawn = obstacles::draw(&facts.obstacles, facts.planar, facts.ceiling);
        let mut entity = SceneEntity::empty("obstacles", ns);
        entity.spheres = drawn.spheres;
        entity.cubes = drawn.cubes;
        entity.cylinders = drawn.cylinders;
        entities.push(entity);
    }
    SceneUpdate {
        deletions: [],
        entities,
    }
}

fn mode_name(m: Mode) -> &'static str {
    match m {
        Mode::Bearing => "bearing",
        Mode::Rigidity => "rigidity",
        Mode::Leader => "leader",
    }
}

fn phase_name(p: CbfPhase) -> &'static str {
    match p {
        CbfPhase::Pending => "pending",
        CbfPhase::Active => "active",
        CbfPhase::Reached => "reached",
    }
}

fn qp_status_name(s: QpStatus) -> &'static str {
    match s {
        QpStatus::NotRun => "not-run",
        QpStatus::Optimal => "optimal",
        QpStatus::NotConverged => "not-converged",
        QpStatus::DataRejected => "data-rejected",
        QpStatus::InfeasibleInBounds => "infeasible-in-bounds",
    }
}

/// `swarm.AgentState`: one agent's state for the Plot and State Transitions panels.
#[derive(Debug, Serialize)]
pub struct AgentState {
    timestamp: Time,
    tick: u64,
    id: u32,
    mode: &'static str,
    cbf_phase: &'static str,
    barrier: f64,
    qp_active: bool,
    qp_status: &'static str,
    safety_constraints: u8,
    reach_relaxed: bool,
    safety_braked: bool,
    formation_error: f64,
    control_loop_us: f64,
    applied: &'static str,
    input: [f64; 3],
}

/// Agent `i`'s state at `frame`: from the command physics holds for it and what it applied.
pub fn agent_state(facts: &SwarmFacts, frame: &Frame, i: usize) -> AgentState {
    let d = &frame.commands[i].diagnostics;
    let applied: Applied = frame.applied[i];
    AgentState {
        timestamp: timestamp((frame.time * 1e9).round() as u64),
        tick: frame.tick,
        id: facts.ids[i],
        mode: mode_name(d.mode),
        cbf_phase: phase_name(d.cbf_phase),
        barrier: d.barrier,
        qp_active: d.qp_active != 0,
        qp_status: qp_status_name(d.qp_status),
        safety_constraints: d.safety_constraints,
        reach_relaxed: d.reach_relaxed != 0,
        safety_braked: d.safety_braked != 0,
        formation_error: facts.formation_error(i, frame.positions[i], frame.time),
        control_loop_us: frame.timing.control_loop_ns[i] as f64 / 1e3,
        applied: applied.name(),
        input: frame.inputs[i].into(),
    }
}

/// `swarm.Rigidity`: the rigidity monitor.
#[derive(Debug, Serialize)]
pub struct Rigidity {
    pub timestamp: Time,
    pub log10_det_bff: f64,
    pub min_log10_det_bff: f64,
    pub rigidity_lost: bool,
    pub sensed_edges: usize,
}

#[cfg(test)]
mod tests {
    use super::*;
    use swarm_world::World;

    /// The embedded case (iii) at its start: the scenario, its facts, its first frame and the
    /// sensing edges of that frame.
    fn case_iii_at_start() -> (Scenario, SwarmFacts, Frame, Vec<(usize, usize)>) {
        let s = Scenario::from_toml(swarm_model::DEFAULT_SCENARIO, "t").unwrap();
        let facts = SwarmFacts::new(&s);
        let mut frame = Frame::new(s.agents.len());
        frame.positions = World::new(&s)
            .bodies()
            .iter()
            .map(|b| b.position())
            .collect();
        let edges = facts.range.edges(&frame.positions);
        (s, facts, frame, edges)
    }

    #[test]
    fn the_scene_draws_every_robot_and_paints_broken_reference_links_red() {
        let (s, facts, mut frame, edges) = case_iii_at_start();
        let n = s.agents.len();
        let v = serde_json::to_value(scene(&facts, &frame, &edges, true)).unwrap();
        let e = &v["entities"][0];
        assert_eq!(e["spheres"].as_array().unwrap().len(), n);
        assert_eq!(
            e["lines"][0]["points"].as_array().unwrap().len(),
            2 * edges.len()
        );
        let references = 2 * s.follower_indices().len();
        assert_eq!(
            e["lines"][1]["points"].as_array().unwrap().len(),
            2 * references
        );
        assert!(e["lines"][2]["points"].as_array().unwrap().is_empty());
        // Move a follower far away: its two reference links break.
        let f = s.follower_indices()[0];
        frame.positions[f] += Vec3::new(1e3, 0.0, 0.0);
        let v = serde_json::to_value(scene(&facts, &frame, &[], true)).unwrap();
        let red = v["entities"][0]["lines"][2]["points"]
            .as_array()
            .unwrap()
            .len();
        assert!(red >= 4, "{red}");
        assert_eq!(v["entities"][0]["timestamp"], json!({"sec": 0, "nsec": 0}));
    }

    #[test]
    fn timestamps_split_into_seconds_and_nanoseconds() {
        let t = serde_json::to_value(timestamp(12_345_678_901)).unwrap();
        assert_eq!(t, json!({"sec": 12, "nsec": 345_678_901}));
        let l = serde_json::to_value(log(1, Level::Warning, "physics", "agent 3 missed 3 ticks"));
        assert_eq!(l.unwrap()["level"], 3);
    }

    /// Whether `value` conforms to `schema` as far as this recording's schemas go: the type,
    /// every property known, integer enums one of their members, array items each conforming.
    fn conforms(value: &Value, schema: &Value, at: &str) -> Result<(), String> {
        if let Some(members) = schema["oneOf"].as_array() {
            return members
                .iter()
                .any(|m| m["const"] == *value)
                .then_some(())
                .ok_or(format!("{at}: {value} is no member"));
        }
        let ok = match schema["type"].as_str() {
            Some("object") => value.as_object().is_some_and(|o| {
                o.iter().all(|(k, v)| {
                    conforms(v, &schema["properties"][k], &format!("{at}.{k}")).is_ok()
                })
            }),
            Some("array") => value.as_array().is_some_and(|a| {
                a.iter()
                    .all(|v| conforms(v, &schema["items"], &format!("{at}[]")).is_ok())
            }),
            Some("number") => value.is_number(),
            Some("integer") => value.is_u64() || value.is_i64(),
            Some("string") => value.is_string(),
            Some("boolean") => value.is_boolean(),
            _ => false,
        };
        ok.then_some(())
            .ok_or(format!("{at}: {value} does not conform"))
    }

    #[test]
    fn the_foxglove_schemas_are_complete_and_every_message_conforms() {
        let scene_schema = json_schema(SCENE_SCHEMA);
        let entity = &scene_schema["properties"]["entities"]["items"];
        let primitives = [
            "arrows",
            "cubes",
            "spheres",
            "cylinders",
            "lines",
            "triangles",
            "texts",
            "models",
        ];
        for p in primitives {
            let items = &entity["properties"][p]["items"];
            assert!(
                items["title"].as_str().unwrap().starts_with("foxglove."),
                "{p}"
            );
            assert!(items["properties"]["pose"].is_object(), "{p} has a pose");
        }
        let line = &entity["properties"]["lines"]["items"]["properties"];
        assert_eq!(line["type"]["oneOf"].as_array().unwrap().len(), 3);
        let log_schema = json_schema(LOG_SCHEMA);
        assert_eq!(
            log_schema["properties"]["level"]["oneOf"]
                .as_array()
                .unwrap()
                .len(),
            6
        );

        let (_, facts, frame, edges) = case_iii_at_start();
        let scene = serde_json::to_value(scene(&facts, &frame, &edges, true)).unwrap();
        conforms(&scene, &scene_schema, "scene").unwrap();
        let log = serde_json::to_value(log(7, Level::Error, "physics", "agent 3 down")).unwrap();
        conforms(&log, &log_schema, "log").unwrap();
        // The check itself refuses what does not conform.
        let mut bad = log.clone();
        bad["level"] = json!(9);
        assert!(conforms(&bad, &log_schema, "log").is_err());
        bad["level"] = json!(2);
        bad["unknown"] = json!(1);
        assert!(conforms(&bad, &log_schema, "log").is_err());
    }
}
