//! Live telemetry of a long run, computed on the recorder thread from the frames it already
//! receives: every second a status file (ticks, misses, tick-latency p99 and max so far, the
//! rigidity margin) that the orchestrator turns into status lines, and every interval one
//! entry per histogram in an HdrHistogram interval log (`latency-intervals.hlog`).

use crate::latency::empty_histogram;
use hdrhistogram::serialization::interval_log::{IntervalLogWriterBuilder, Tag};
use hdrhistogram::serialization::V2DeflateSerializer;
use hdrhistogram::Histogram;
use serde::{Deserialize, Serialize};
use std::io::Write;
use std::path::PathBuf;
use std::time::{Duration, SystemTime};
use swarm_runtime::files::write_json_line;
use swarm_world::{Frame, Recorder};

/// Where and how often telemetry is written.
#[derive(Clone, Debug)]
pub struct TelemetryConfig {
    /// Status file, rewritten atomically.
    pub status_path: PathBuf,
    /// HdrHistogram interval log.
    pub log_path: PathBuf,
    pub status_every_ticks: u64,
    pub interval_ticks: u64,
    pub dt: f64,
}

/// Raised whenever a field of [`LiveStatus`] changes meaning or is removed.
pub const LIVE_STATUS_SCHEMA_VERSION: u32 = 1;

/// The status file's content.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct LiveStatus {
    pub schema_version: u32,
    pub ticks: u64,
    /// Mission time (s).
    pub t: f64,
    /// Agent-ticks missed so far.
    pub deadline_misses: u64,
    pub tick_latency_p99_ns: u64,
    pub tick_latency_max_ns: u64,
    /// The latest `log10|det B_ff|` and the smallest so far.
    pub log10_det_bff: f64,
    pub min_log10_det_bff: f64,
    pub rigidity_lost: bool,
    /// Interval histograms written so far.
    pub intervals: u64,
}

pub struct Telemetry {
    config: TelemetryConfig,
    status: LiveStatus,
    total_tick: Histogram<u64>,
    interval_tick: Histogram<u64>,
    interval_loop: Histogram<u64>,
    interval_start: u64,
    serializer: V2DeflateSerializer,
    started: SystemTime,
}

impl Telemetry {
    pub fn new(config: TelemetryConfig) -> Self {
        let _ = std::fs::remove_file(&config.log_path);
        Telemetry {
            config,
            status: LiveStatus {
                schema_version: LIVE_STATUS_SCHEMA_VERSION,
                ..LiveStatus::default()
            },
            total_tick: empty_histogram(),
            interval_tick: empty_histogram(),
            interval_loop: empty_histogram(),
            interval_start: 0,
            serializer: V2DeflateSerializer::new(),
            started: SystemTime::now(),
        }
    }

    /// Takes one frame (after the recorder observed it).
    pub fn observe(&mut self, frame: &Frame, recorder: &Recorder) {
        if frame.is_final {
            self.write_interval(frame.tick);
            self.write_status(frame, recorder);
            return;
        }
        let timing = &frame.timing;
        self.total_tick.saturating_record(timing.tick_latency_ns);
        self.interval_tick.saturating_record(timing.tick_latency_ns);
        for &ns in timing.control_loop_ns.iter().filter(|&&ns| ns > 0) {
            self.interval_loop.saturating_record(ns);
        }
        self.status.deadline_misses += u64::from(timing.misses);
        let next = frame.tick + 1;
        if next.is_multiple_of(self.config.interval_ticks) {
            self.write_interval(next);
        }
        if next.is_multiple_of(self.config.status_every_ticks) {
            self.write_status(frame, recorder);
        }
    }

    fn write_status(&mut self, frame: &Frame, recorder: &Recorder) {
        let (now, min) = recorder.rigidity_margin();
        let s = &mut self.status;
        s.ticks = frame.tick + u64::from(!frame.is_final);
        s.t = s.ticks as f64 * self.config.dt;
        s.tick_latency_p99_ns = self.total_tick.value_at_quantile(0.99);
        s.tick_latency_max_ns = self.total_tick.max();
        s.log10_det_bff = now;
        s.min_log10_det_bff = min;
        s.rigidity_lost = recorder.rigidity_lost();
        // Telemetry is best effort: a full disk must not stop the run.
        let _ = write_json_line(&self.config.status_path, "live status", &self.status);
    }

    fn write_interval(&mut self, end_tick: u64) {
        if end_tick <= self.interval_start {
            return;
        }
        let dt = self.config.dt;
        let start = Duration::from_secs_f64(self.interval_start as f64 * dt);
        let length = Duration::from_secs_f64((end_tick - self.interval_start) as f64 * dt);
        let mut builder = IntervalLogWriterBuilder::new();
        builder
            .with_start_time(self.started)
            .with_base_time(self.started);
        let first = self.status.intervals == 0;
        if first {
            builder.add_comment(" swarm runtime: latency per interval, values in ns");
        }
        let mut chunk = Vec::new();
        if let Ok(mut w) = builder.begin_log_with(&mut chunk, &mut self.serializer) {
            for (tag, h) in [
                ("tick_latency", &self.interval_tick),
                ("control_loop", &self.interval_loop),
            ] {
                let _ = w.write_histogram(h, start, length, Tag::new(tag));
            }
        }
        // Each writer starts with the log's header lines; the file keeps the first ones.
        let text = String::from_utf8_lossy(&chunk);
        let body: String = text
            .lines()
            .filter(|l| first || !l.starts_with('#'))
            .map(|l| format!("{l}\n"))
            .collect();
        let file = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&self.config.log_path);
        if let Ok(mut f) = file {
            let _ = f.write_all(body.as_bytes());
        }
        self.interval_tick.reset();
        self.interval_loop.reset();
        self.interval_start = end_tick;
        self.status.intervals += 1;
    }
}
