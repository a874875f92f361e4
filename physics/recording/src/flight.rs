//! The flight recorder: follows the run frame by frame (on physics's recorder thread, or inline
//! in `sim`) and writes `recording.mcap`: every tick's measurement and command of every agent,
//! the inputs physics applied, the state at the record period, the Foxglove topics, and faults as
//! log messages; the scenario as an attachment. In black-box mode it keeps only the window
//! around each fault.

use crate::blackbox::{Blackbox, Block, Keep};
use crate::foxglove::{self, Level, SwarmFacts};
pub use crate::mode::{RecordMode, RecordingStats, Trigger};
use crate::schema::{self, COMMAND_TOPIC, MEASUREMENT_TOPIC, STATE_TOPIC, TICK_TOPIC};
use crate::wire::Encoder;
use mcap::records::{MessageHeader, Metadata};
use mcap::{Attachment, Writer};
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use swarm_model::messages::Measurement;
use swarm_model::Scenario;
use swarm_world::{Applied, Frame, Recorder, Rejection, World};

/// The MCAP profile string: no ROS profile applies.
pub const PROFILE: &str = "";
/// Chunks are compressed with zstd: recordings about 4x smaller for about 2 % of a core on the
/// recorder thread at 8 agents, 1 kHz (docs/RECORDING.md).
pub const COMPRESSION: Option<mcap::Compression> = Some(mcap::Compression::Zstd);

/// The MCAP header's library string.
pub fn library() -> String {
    format!("swarm-recording {}", env!("CARGO_PKG_VERSION"))
}
pub const RECORDING_FORMAT_VERSION: u32 = 1;
/// How long one agent must go without a valid command, or physics coast, for the black box to
/// call it a fault: longer than the few-millisecond stalls this VM has every few seconds (they
/// are in the counts and histograms), shorter than any crash or hang (a rejoin takes 30-60 ms,
/// hang detection 200 ms).
pub const BURST_S: f64 = 0.02;
/// Faults kept in the recording's statistics; later ones are only counted.
const MAX_TRIGGERS: usize = 256;

/// Why the recording failed.
#[derive(Debug, thiserror::Error)]
pub enum FlightError {
    #[error("cannot create {}", path.display())]
    Create {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("cannot write {}: the recording stops short", path.display())]
    Write {
        path: PathBuf,
        #[source]
        source: mcap::McapError,
    },
}

/// Channel ids of the recording's topics.
struct Channels {
    measurement: u16,
    command: u16,
    tick: u16,
    state: u16,
    scene: u16,
    rigidity: u16,
    log: u16,
    agent_state: Vec<u16>,
}

/// What the time-series recorder knows of the tick it just observed and the flight recorder
/// shows: the rigidity monitor and the sensed edges (computed once, by the recorder).
#[derive(Clone, Copy, Debug, Default)]
pub struct Observed<'a> {
    pub log10_det: f64,
    pub min_log10_det: f64,
    pub lost: bool,
    pub edges: &'a [(usize, usize)],
    /// The radius broken this tick after holding on the last.
    pub breaches: [Option<swarm_world::recorder::Breach>; 2],
}

impl Observed<'_> {
    /// `recorder` after it observed the tick.
    pub fn of(recorder: &Recorder) -> Observed<'_> {
        let (log10_det, min_log10_det) = recorder.rigidity_margin();
        Observed {
            log10_det,
            min_log10_det,
            lost: recorder.rigidity_lost(),
            edges: recorder.edges(),
            breaches: *recorder.safety_breaches(),
        }
    }
}

pub struct FlightRecorder {
    writer: Option<Writer<BufWriter<File>>>,
    path: PathBuf,
    channels: Channels,
    sequences: BTreeMap<u16, u32>,
    facts: SwarmFacts,
    /// Re-senses each frame: the measurement physics sent is a pure function of the state.
    world: World,
    measurement: Measurement,
    record_every: u64,
    period_ns: u64,
    blackbox: Option<Blackbox>,
    block: Block,
    misses_in_a_row: Vec<u32>,
    last_sequence: Vec<u64>,
    was_rigid: bool,
    coasted_in_a_row: u32,
    /// [`BURST_S`] in ticks.
    burst_ticks: u32,
    last_tick: Option<u64>,
    stats: RecordingStats,
    error: Option<FlightError>,
}

impl FlightRecorder {
    /// Creates `path` with the scenario's text (`scenario_toml`) attached and `run` (how the
    /// run is paced) in its metadata.
    pub fn create(
        path: &Path,
        scenario: &Scenario,
        scenario_toml: &str,
        mode: RecordMode,
        run: &str,
    ) -> Result<FlightRecorder, FlightError> {
        let file = File::create(path).map_err(|source| FlightError::Create {
            path: path.to_path_buf(),
            source,
        })?;
        let write_err = |source| FlightError::Write {
            path: path.to_path_buf(),
            source,
        };
        let mut w = mcap::WriteOptions::new()
            .profile(PROFILE)
            .library(library())
            .compression(COMPRESSION)
            .compression_level(1)
            // On the recorder thread itself: zstd's default worker pool would add a thread per
            // core at normal priority beside the real-time loop and the agents.
            .compression_threads(0)
            .create(BufWriter::with_capacity(1 << 20, file))
            .map_err(write_err)?;
        let channels = Channels::declare(&mut w, &scenario.ids()).map_err(write_err)?;
        write_header(&mut w, scenario, scenario_toml, mode, run).map_err(write_err)?;
        let period_ns = scenario.period_ns();
        let n = scenario.agents.len();
        let blackbox = match mode {
            RecordMode::Full => None,
            RecordMode::Blackbox { window_s } => Some(Blackbox::new(
                (window_s * 1e9 / period_ns as f64).round() as u64,
            )),
        };
        Ok(FlightRecorder {
            writer: Some(w),
            path: path.to_path_buf(),
            channels,
            sequences: BTreeMap::new(),
            facts: SwarmFacts::new(scenario),
            world: World::new(scenario),
            measurement: Measurement::default(),
            record_every: scenario.record_every(),
            period_ns,
            blackbox,
            block: Block::default(),
            misses_in_a_row: vec![0; n],
            last_sequence: vec![0; n],
            was_rigid: true,
            coasted_in_a_row: 0,
            burst_ticks: ((BURST_S / scenario.simulation.dt).round() as u32).max(1),
            last_tick: None,
            stats: RecordingStats {
                path: path.to_path_buf(),
                mode: mode.to_string(),
                ..RecordingStats::default()
            },
            error: None,
        })
    }

    /// Records one frame; `rigidity` is the time-series recorder's view of the same tick.
    pub fn observe(&mut self, frame: &Frame, observed: Observed<'_>) {
        if let Some(last) = self.last_tick {
            let expected = last + 1;
            self.stats.ticks_missing += frame.tick.saturating_sub(expected);
        }
        self.last_tick = Some(frame.tick);
        self.stats.commands_not_recorded += u64::from(frame.offers.overflowed);
        let mut block = match self.blackbox.as_mut() {
            Some(bb) => bb.take_block(),
            None => std::mem::take(&mut self.block),
        };
        block.clear(frame.tick);
        let fault = self.encode(frame, observed, &mut block);
        match self.blackbox.as_mut() {
            None => {
                self.write_block(&block);
                self.block = block;
            }
            Some(_) => self.keep_or_write(block, fault),
        }
    }

    fn keep_or_write(&mut self, block: Block, fault: bool) {
        let Some(mut bb) = self.blackbox.take() else {
            return;
        };
        let (keep, flushed) = bb.after_tick(fault);
        let flushed: Vec<Block> = flushed.collect();
        for b in flushed {
            self.write_block(&b);
            bb.recycle(b);
        }
        match keep {
            Keep::Write => {
                self.write_block(&block);
                bb.recycle(block);
            }
            Keep::Ring => bb.hold(block),
        }
        self.stats.windows = bb.windows;
        self.blackbox = Some(bb);
    }

    /// Encodes the frame's messages into `block`; true when the tick holds a fault.
    fn encode(&mut self, frame: &Frame, observed: Observed<'_>, block: &mut Block) -> bool {
        let log_time = frame.tick * self.period_ns;
        let ids = &self.facts.ids;
        let is_row = frame.is_final || frame.tick.is_multiple_of(self.record_every);
        if is_row {
            let start = block.bytes.len();
            schema::encode_state(frame, ids, &mut Encoder::append(&mut block.bytes));
            block.close(self.channels.state, log_time, log_time, start);
        }
        let mut faults: Vec<(Level, String)> = Vec::new();
        if !frame.is_final && !frame.timing.coasted {
            self.world
                .restore(frame.tick, &frame.bodies, &frame.last_inputs);
            for i in 0..ids.len() {
                self.world.sense(i, &mut self.measurement);
                self.measurement.release_ns = frame.timing.release_ns;
                self.measurement.published_ns = frame.timing.published_ns[i];
                let start = block.bytes.len();
                schema::encode_measurement(
                    &self.measurement,
                    &mut Encoder::append(&mut block.bytes),
                );
                let publish = nonzero_or(frame.timing.published_ns[i], log_time);
                block.close(self.channels.measurement, log_time, publish, start);
            }
        }
        for offer in frame.offers.offers() {
            let id = ids[offer.agent];
            let start = block.bytes.len();
            schema::encode_offer(
                id,
                frame.tick,
                offer,
                &mut Encoder::append(&mut block.bytes),
            );
            let publish = nonzero_or(offer.received_ns, log_time);
            block.close(self.channels.command, log_time, publish, start);
            match offer.verdict {
                Ok(()) | Err(Rejection::Stale) => {}
                Err(why) => faults.push((
                    Level::Error,
                    format!("agent {id}: command rejected ({})", why.name()),
                )),
            }
            let seq = offer.command.sequence;
            if seq == 1 && self.last_sequence[offer.agent] > 1 {
                faults.push((
                    Level::Warning,
                    format!("agent {id}: a new controller answers (restarted)"),
                ));
            }
            self.last_sequence[offer.agent] = seq;
        }
        if !frame.is_final {
            let start = block.bytes.len();
            schema::encode_tick(frame, ids, &mut Encoder::append(&mut block.bytes));
            block.close(self.channels.tick, log_time, log_time, start);
            self.track_misses(frame, &mut faults);
        }
        if observed.lost && self.was_rigid {
            faults.push((Level::Error, "rigidity lost: B_ff is singular".into()));
        }
        self.was_rigid = !observed.lost;
        for breach in observed.breaches.iter().flatten() {
            faults.push((Level::Error, breach.to_string()));
        }
        if is_row {
            self.encode_foxglove(frame, observed, log_time, block);
        }
        for (level, message) in &faults {
            let start = block.bytes.len();
            let value = foxglove::log(log_time, *level, "physics", message);

            // Serializing a JSON value into memory cannot fail.
            let _ = serde_json::to_writer(&mut block.bytes, &value);
            block.close(self.channels.log, log_time, log_time, start);
            self.stats.faults += 1;
            if self.stats.triggers.len() < MAX_TRIGGERS {
                self.stats.triggers.push(Trigger {
                    tick: frame.tick,
                    t: frame.time,
                    reason: message.clone(),
                });
            }
        }
        !faults.is_empty()
    }

    fn track_misses(&mut self, frame: &Frame, faults: &mut Vec<(Level, String)>) {
        let burst = self.burst_ticks;
        let ms = |ticks: u32| f64::from(ticks) * self.period_ns as f64 / 1e6;
        if frame.timing.coasted {
            self.coasted_in_a_row += 1;
            if self.coasted_in_a_row == burst {
                faults.push((
                    Level::Warning,
                    format!("physics stalled: {:.0} ms of ticks coasted", ms(burst)),
                ));
            }
            return;
        }
        self.coasted_in_a_row = 0;
        for (i, applied) in frame.applied.iter().enumerate() {
            let missed = matches!(applied, Applied::Held | Applied::Braked);
            let run = &mut self.misses_in_a_row[i];
            *run = if missed { run.saturating_add(1) } else { 0 };
            if *run == burst {
                faults.push((
                    Level::Warning,
                    format!(
                        "agent {}: no valid command for {:.0} ms ({} ticks, {})",
                        self.facts.ids[i],
                        ms(burst),
                        burst,
                        applied.name()
                    ),
                ));
            }
        }
    }

    fn encode_foxglove(&self, frame: &Frame, r: Observed<'_>, log_time: u64, block: &mut Block) {
        fn json(channel: u16, value: &impl serde::Serialize, log_time: u64, block: &mut Block) {
            let start = block.bytes.len();
            // Serializing plain data into memory cannot fail.
            let _ = serde_json::to_writer(&mut block.bytes, value);
            block.close(channel, log_time, log_time, start);
        }
        // Obstacles do not move: with the first row of every second, and the last.
        let ticks_per_second = (1_000_000_000 / self.period_ns.max(1)).max(1);
        let with_obstacles = frame.is_final || frame.tick % ticks_per_second < self.record_every;
        let scene = foxglove::scene(&self.facts, frame, r.edges, with_obstacles);
        json(self.channels.scene, &scene, log_time, block);
        let rigidity = foxglove::Rigidity {
            timestamp: foxglove::timestamp(log_time),
            log10_det_bff: r.log10_det,
            min_log10_det_bff: r.min_log10_det,
            rigidity_lost: r.lost,
            sensed_edges: r.edges.len(),
        };
        json(self.channels.rigidity, &rigidity, log_time, block);
        if frame.is_final {
            return;
        }
        for i in 0..self.facts.ids.len() {
            let state = foxglove::agent_state(&self.facts, frame, i);
            json(self.channels.agent_state[i], &state, log_time, block);
        }
    }

    fn write_block(&mut self, block: &Block) {
        let Some(w) = self.writer.as_mut() else {
            return;
        };
        for e in &block.entries {
            let sequence = self.sequences.entry(e.channel).or_insert(0);
            *sequence += 1;
            let header = MessageHeader {
                channel_id: e.channel,
                sequence: *sequence,
                log_time: e.log_time,
                publish_time: e.publish_time,
            };
            if let Err(source) = w.write_to_known_channel(&header, block.message(e)) {
                self.fail(source);
                return;
            }
            self.stats.messages += 1;
        }
        self.stats.ticks_recorded += 1;
    }

    fn fail(&mut self, source: mcap::McapError) {
        // Once the file has a gap it is never finished: it reads as cut short, not as whole.
        self.writer = None;
        self.error.get_or_insert(FlightError::Write {
            path: self.path.clone(),
            source,
        });
    }

    /// Writes what the black box still holds (the end of a run is a window), closes the file
    /// with its summary and footer, and returns how it went.
    pub fn finish(mut self) -> (RecordingStats, Option<FlightError>) {
        if let Some(mut bb) = self.blackbox.take() {
            let held: Vec<Block> = bb.drain_all().collect();
            if !held.is_empty() && !bb.in_window() {
                bb.windows += 1;
            }
            for b in held {
                self.write_block(&b);
            }
            self.stats.windows = bb.windows;
        }
        if let Some(mut w) = self.writer.take() {
            // The last record before the summary: it says the recorder closed the file, and
            // cannot hold the file's own final size (report.json, attached afterwards, has it).
            let mut closing = serde_json::to_value(&self.stats).unwrap_or_default();
            if let Some(fields) = closing.as_object_mut() {
                fields.remove("bytes");
                fields.insert("complete".into(), serde_json::Value::Bool(true));
            }
            let stats = closing.to_string();
            let closed = w
                .write_metadata(&Metadata {
                    name: "recording".into(),
                    metadata: BTreeMap::from([("stats".into(), stats)]),
                })
                .and_then(|()| w.finish().map(|_| ()));
            match closed {
                Ok(()) => self.stats.complete = true,
                Err(source) => self.fail(source),
            }
        }
        self.stats.bytes = std::fs::metadata(&self.path).map_or(0, |m| m.len());
        if let Some(e) = &self.error {
            self.stats.error = Some(swarm_model::errors::DisplayChain(e).to_string());
        }
        (self.stats, self.error)
    }
}

fn nonzero_or(ns: u64, fallback: u64) -> u64 {
    if ns == 0 {
        fallback
    } else {
        ns
    }
}

impl Channels {
    /// Declares every topic's schema and channel, the agents' state topics for `ids`.
    fn declare<W: std::io::Write + std::io::Seek>(
        w: &mut Writer<W>,
        ids: &[u32],
    ) -> Result<Channels, mcap::McapError> {
        let no_meta = BTreeMap::new();
        let ros1 = |w: &mut Writer<_>, (name, text): (&str, &str), topic: &str| {
            let schema = w.add_schema(name, "ros1msg", text.as_bytes())?;
            w.add_channel(schema, topic, "ros1", &no_meta)
        };
        let measurement = ros1(w, schema::MEASUREMENT_SCHEMA, MEASUREMENT_TOPIC);
        let command = ros1(w, schema::COMMAND_SCHEMA, COMMAND_TOPIC);
        let tick = ros1(w, schema::TICK_SCHEMA, TICK_TOPIC);
        let state = ros1(w, schema::STATE_SCHEMA, STATE_TOPIC);
        let json = |w: &mut Writer<_>, name: &str, topic: &str| {
            let text = foxglove::json_schema(name).to_string();
            let schema = w.add_schema(name, "jsonschema", text.as_bytes())?;
            w.add_channel(schema, topic, "json", &BTreeMap::new())
        };
        let scene = json(w, foxglove::SCENE_SCHEMA, foxglove::SCENE_TOPIC);
        let rigidity = json(w, foxglove::RIGIDITY_SCHEMA, foxglove::RIGIDITY_TOPIC);
        let log = json(w, foxglove::LOG_SCHEMA, foxglove::LOG_TOPIC);
        let agent_state: Result<Vec<u16>, _> = ids
            .iter()
            .map(|&id| {
                json(
                    w,
                    foxglove::AGENT_STATE_SCHEMA,
                    &foxglove::agent_state_topic(id),
                )
            })
            .collect();
        Ok(Channels {
            measurement: measurement?,
            command: command?,
            tick: tick?,
            state: state?,
            scene: scene?,
            rigidity: rigidity?,
            log: log?,
            agent_state: agent_state?,
        })
    }
}

/// The scenario's text as an attachment and the run's metadata, before any message.
fn write_header<W: std::io::Write + std::io::Seek>(
    w: &mut Writer<W>,
    scenario: &Scenario,
    scenario_toml: &str,
    mode: RecordMode,
    run: &str,
) -> Result<(), mcap::McapError> {
    w.attach(&Attachment {
        log_time: 0,
        create_time: 0,
        name: "scenario.toml".into(),
        media_type: "application/toml".into(),
        data: scenario_toml.as_bytes().into(),
    })?;
    let period_ns = scenario.period_ns();
    w.write_metadata(&Metadata {
        name: "run".into(),
        metadata: BTreeMap::from([
            (
                "recording_format".into(),
                RECORDING_FORMAT_VERSION.to_string(),
            ),
            (
                "message_format".into(),
                swarm_model::messages::MESSAGE_FORMAT_VERSION.to_string(),
            ),
            ("scenario".into(), scenario.name.clone()),
            ("period_ns".into(), period_ns.to_string()),
            ("run".into(), run.into()),
            ("record".into(), mode.to_string()),
            ("log_time".into(), "mission time, tick * period_ns".into()),
        ]),
    })?;
    Ok(())
}

#[cfg(test)]
mod tests;
