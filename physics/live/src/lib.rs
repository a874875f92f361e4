//! The live view: a run's Foxglove topics (the recording's: `/foxglove/scene`,
//! `/foxglove/rigidity`, `/foxglove/log`, `/foxglove/agent/<id>/state`, with the same JSON schemas)
//! served over the Foxglove WebSocket protocol by the Foxglove SDK while the run goes. The
//! recorder calls [`LiveView::observe`] with every frame it sees; the view sends one at its
//! display rate (wall clock) and only while a client subscribes, so with no client it costs a
//! clock read per frame. The SDK queues each client's messages and drops the oldest past
//! [`BACKLOG`]: a slow or stuck client is thinned, never waited for. Nothing here is on a tick:
//! the recorder runs after it, on its own thread in `run` and for large swarms in `sim`.

use foxglove::{ChannelBuilder, Context, PartialMetadata, RawChannel, Schema, WebSocketServer};
use std::net::{IpAddr, SocketAddr};
use std::sync::Arc;
use std::time::{Duration, Instant};
use swarm_model::Scenario;
use swarm_recording::flight::Observed;
use swarm_recording::foxglove::{self as topics, Level, SwarmFacts};
use swarm_world::Frame;

/// Messages queued per client before the oldest go.
pub const BACKLOG: usize = 1024;
/// Foxglove's own default port.
pub const DEFAULT_PORT: u16 = 8765;

#[derive(Debug, thiserror::Error)]
pub enum LiveError {
    #[error(
        "--live {0}: the live view is neither authenticated nor encrypted, so it binds to \
         loopback only (127.0.0.1 or ::1); from another host, reach it through an SSH tunnel \
         (ssh -L {port}:127.0.0.1:{port} <host>)",
        port = .0.port()
    )]
    NotLoopback(SocketAddr),
    #[error(
        "--live-rate-hz {0}: the display rate must be a number of frames per second in (0, 1000]"
    )]
    Rate(f64),
    #[error("the live view cannot start on {address}: {reason}")]
    Start { address: SocketAddr, reason: String },
}

/// Where and how often.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LiveOptions {
    pub address: SocketAddr,
    /// Frames sent per second of wall time.
    pub rate_hz: f64,
}

impl LiveOptions {
    pub fn check(&self) -> Result<(), LiveError> {
        if !self.address.ip().is_loopback() {
            return Err(LiveError::NotLoopback(self.address));
        }
        if !(self.rate_hz > 0.0 && self.rate_hz <= 1000.0) {
            return Err(LiveError::Rate(self.rate_hz));
        }
        Ok(())
    }

    pub fn loopback(port: u16, rate_hz: f64) -> LiveOptions {
        LiveOptions {
            address: SocketAddr::new(IpAddr::from([127, 0, 0, 1]), port),
            rate_hz,
        }
    }
}

/// The server and its channels.
pub struct LiveView {
    server: Option<foxglove::WebSocketServerHandle>,
    /// The channels' and the server's context: it lives as long as they are served.
    _context: Arc<Context>,
    port: u16,
    scene: Arc<RawChannel>,
    rigidity: Arc<RawChannel>,
    log: Arc<RawChannel>,
    states: Vec<Arc<RawChannel>>,
    facts: SwarmFacts,
    period: Duration,
    last_sent: Option<Instant>,
    /// Obstacles go with the first frame a client sees and then once a second (they are static).
    obstacles_sent: Option<Instant>,
    bytes: Vec<u8>,
    /// Frames sent, for the run's report.
    pub frames_sent: u64,
}

impl LiveView {
    /// Starts serving `scenario`'s run; the server's threads are the SDK's.
    pub fn start(scenario: &Scenario, options: &LiveOptions) -> Result<LiveView, LiveError> {
        options.check()?;
        let context = Context::new();
        let channel = |topic: &str, schema: &str| {
            let text = topics::json_schema(schema).to_string();
            ChannelBuilder::new(topic)
                .context(&context)
                .message_encoding("json")
                .schema(Schema::new(schema, "jsonschema", text.into_bytes()))
                .build_raw()
        };
        let failed = |reason: String| LiveError::Start {
            address: options.address,
            reason,
        };
        let scene = channel(topics::SCENE_TOPIC, topics::SCENE_SCHEMA)
            .map_err(|e| failed(e.to_string()))?;
        let rigidity = channel(topics::RIGIDITY_TOPIC, topics::RIGIDITY_SCHEMA)
            .map_err(|e| failed(e.to_string()))?;
        let log =
            channel(topics::LOG_TOPIC, topics::LOG_SCHEMA).map_err(|e| failed(e.to_string()))?;
        let states = scenario
            .agents
            .iter()
            .map(|a| channel(&topics::agent_state_topic(a.id), topics::AGENT_STATE_SCHEMA))
            .collect::<Result<Vec<_>, _>>()
            .map_err(|e| failed(e.to_string()))?;
        let server = WebSocketServer::new()
            .name(format!("swarm formation: {}", scenario.name))
            .bind(options.address.ip().to_string(), options.address.port())
            .context(&context)
            .message_backlog_size(BACKLOG)
            .start_blocking()
            .map_err(|e| failed(e.to_string()))?;
        Ok(LiveView {
            port: server.port(),
            server: Some(server),
            _context: context,
            scene,
            rigidity,
            log,
            states,
            facts: SwarmFacts::new(scenario),
            period: Duration::from_secs_f64(1.0 / options.rate_hz),
            last_sent: None,
            obstacles_sent: None,
            bytes: Vec::new(),
            frames_sent: 0,
        })
    }

    /// The port it listens on (the one asked for, or the system's choice for port 0).
    pub fn port(&self) -> u16 {
        self.port
    }

    /// Clients connected now.
    pub fn clients(&self) -> usize {
        self.server.as_ref().map_or(0, |s| s.client_count())
    }

    /// One frame the recorder saw and what it made of it: faults go out as they happen, the
    /// scene at the display rate and with the final frame.
    pub fn observe(&mut self, frame: &Frame, observed: &Observed<'_>) {
        let ns = (frame.time * 1e9).round() as u64;
        for breach in observed.breaches.iter().flatten() {
            let message = breach.to_string();
            self.send(
                &self.log.clone(),
                &topics::log(ns, Level::Error, "physics", &message),
                ns,
            );
        }
        let now = Instant::now();
        let due = frame.is_final
            || self
                .last_sent
                .is_none_or(|t| now.duration_since(t) >= self.period);
        if !due
            || !self.scene.has_sinks() && !self.rigidity.has_sinks() && !self.any_state_watched()
        {
            return;
        }
        self.last_sent = Some(now);
        self.frames_sent += 1;
        let with_obstacles = self
            .obstacles_sent
            .is_none_or(|t| now.duration_since(t) >= Duration::from_secs(1));
        if self.scene.has_sinks() {
            if with_obstacles {
                self.obstacles_sent = Some(now);
            }
            let scene = topics::scene(&self.facts, frame, observed.edges, with_obstacles);
            self.send(&self.scene.clone(), &scene, ns);
        }
        let rigidity = topics::Rigidity {
            timestamp: topics::timestamp(ns),
            log10_det_bff: observed.log10_det,
            min_log10_det_bff: observed.min_log10_det,
            rigidity_lost: observed.lost,
            sensed_edges: observed.edges.len(),
        };
        self.send(&self.rigidity.clone(), &rigidity, ns);
        if frame.is_final {
            return;
        }
        for i in 0..self.states.len() {
            let channel = self.states[i].clone();
            if channel.has_sinks() {
                let state = topics::agent_state(&self.facts, frame, i);
                self.send(&channel, &state, ns);
            }
        }
    }

    fn any_state_watched(&self) -> bool {
        self.states.iter().any(|c| c.has_sinks())
    }

    fn send(&mut self, channel: &RawChannel, value: &impl serde::Serialize, ns: u64) {
        if !channel.has_sinks() {
            return;
        }
        self.bytes.clear();
        // Serializing plain data into memory cannot fail.
        let _ = serde_json::to_writer(&mut self.bytes, value);
        channel.log_with_meta(&self.bytes, PartialMetadata { log_time: Some(ns) });
    }

    /// Closes every client's connection and stops the server.
    pub fn stop(mut self) {
        if let Some(server) = self.server.take() {
            server.stop().wait_blocking();
        }
    }
}
