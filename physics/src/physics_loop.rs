//! The physics process's loop: the world's tick pipeline, released at the scenario's rate (or in
//! lockstep as soon as the last tick is done), with the agent processes as its command source and
//! the recorder thread as its sink. Pacing lives here; everything a tick does lives in
//! [`swarm_world::TickPipeline`], the same code the in-process simulator runs.

use crate::latency::LatencyRecorder;
use crate::liveness::{LivenessBoard, LivenessConfig, LivenessTracker, LivenessWriter};
use crate::misses::MissLog;
use crate::pacing::{LoopCounts, Pacing};
use crate::ports::PhysicsPorts;
use crate::recording::{RecordingError, RecordingLink};
use crate::result::RunStatus;
use crate::source::IpcCommandSource;
use crate::telemetry::TelemetryConfig;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;
use swarm_model::Scenario;
use swarm_recording::{FlightError, FlightRecorder, RecordingStats};
use swarm_runtime::clock::{now_ns, sleep_until_ns};
use swarm_world::{CommandBook, RunSummary, TickPipeline, TimeSeries};

/// Sleeps to `release`, or to `spin_ns` before it and then spins to it.
fn wait_for_release(release: u64, spin_ns: u64) {
    if spin_ns == 0 {
        sleep_until_ns(release);
        return;
    }
    sleep_until_ns(release.saturating_sub(spin_ns));
    while now_ns() < release {
        std::hint::spin_loop();
    }
}

/// What the recorder thread writes besides the run's summary.
#[derive(Default)]
pub struct LoopOutputs {
    /// Live telemetry files.
    pub telemetry: Option<TelemetryConfig>,
    /// The liveness file the supervisor reads.
    pub liveness: Option<LivenessConfig>,
    /// `timeseries.csv`, streamed.
    pub csv: Option<PathBuf>,
    /// `recording.mcap`.
    pub flight: Option<FlightRecorder>,
    /// `misses.csv`: every missed agent-tick with the timestamps that explain it.
    pub misses: Option<PathBuf>,
    /// The live view, served from the recorder thread.
    pub live: Option<swarm_live::LiveView>,
}

pub struct PhysicsLoop {
    pipeline: TickPipeline,
    source: IpcCommandSource,
    recording: RecordingLink,
    /// Who answered lately and what physics is doing, for the supervisor (written here and by
    /// the recorder thread, published by the liveness thread).
    liveness: Arc<LivenessBoard>,
    /// `None` when its thread could not start: the supervisor then sees no liveness and says
    /// so, and the run goes on.
    liveness_writer: Option<LivenessWriter>,
    pacing: Pacing,
    period_ns: u64,
    /// Ticks and stalls; the transport's and the recorder's counts join them at the end.
    counts: LoopCounts,
    miss_log: Option<MissLog>,
}

impl PhysicsLoop {
    /// The loop over `ports`, recording to a recorder thread that writes `outputs`.
    pub fn new(
        scenario: &Scenario,
        ports: PhysicsPorts,
        agents_per_process: usize,
        pacing: Pacing,
        safe_stop_after: u32,
        outputs: LoopOutputs,
    ) -> Result<Self, RecordingError> {
        let period_ns = scenario.period_ns();
        // Lockstep must record every tick; real time drops a frame rather than wait.
        let wait = matches!(pacing, Pacing::Lockstep { .. });
        let liveness = Arc::new(LivenessBoard::new(scenario.agents.len()));
        let liveness_writer = outputs.liveness.and_then(|config| {
            LivenessTracker::new(config, scenario.ids(), liveness.clone())
                .spawn()
                .ok()
        });
        let (miss_log, misses) = match &outputs.misses {
            Some(path) => {
                let (log, sender) =
                    MissLog::start(path).map_err(|source| RecordingError::Spawn { source })?;
                (Some(log), Some(sender))
            }
            None => (None, None),
        };
        Ok(PhysicsLoop {
            pipeline: TickPipeline::new(scenario, safe_stop_after),
            source: IpcCommandSource::new(
                ports,
                &scenario.ids(),
                agents_per_process,
                pacing,
                period_ns,
                misses,
            )
            .map_err(|source| RecordingError::Spawn { source })?,
            recording: RecordingLink::start(
                scenario,
                outputs.telemetry,
                outputs.csv,
                outputs.flight,
                outputs.live,
                wait,
                liveness.clone(),
            )?,
            liveness,
            liveness_writer,
            pacing,
            period_ns,
            counts: LoopCounts::default(),
            miss_log,
        })
    }

    /// See [`PhysicsPorts::wait_for_agents`].
    pub fn wait_for_agents(
        &self,
        ids: &[u32],
        process_of: &[usize],
        timeout: Duration,
        stop: impl Fn() -> bool,
    ) -> Result<(), crate::ports::ConnectTimeout> {
        self.source
            .ports()
            .wait_for_agents(ids, process_of, timeout, stop)
    }

    /// Warm-up exchanges with every agent process before the first release (see
    /// [`IpcCommandSource::warm_up`]); how many of `rounds` every process answered.
    pub fn warm_up(&mut self, rounds: u32) -> u32 {
        let world = self.pipeline.world();
        (0..rounds)
            .filter(|_| self.source.warm_up(world, 100_000_000))
            .count() as u32
    }

    /// Sense and publish: the first half of a tick released at `release_ns`.
    pub fn start_tick(&mut self, release_ns: u64) {
        self.pipeline.start_tick(&mut self.source, release_ns);
    }

    /// Collect, settle, record, integrate: the second half.
    pub fn complete_tick(&mut self) {
        let tick = self.pipeline.world().tick();
        self.pipeline
            .complete_tick(&mut self.source, &mut self.recording);
        self.liveness.record(tick, self.pipeline.timing());
        self.counts.ticks += 1;
        self.counts.ticks_with_misses += u64::from(self.pipeline.timing().misses > 0);
    }

    /// One whole tick released at `release_ns`.
    pub fn tick(&mut self, release_ns: u64) {
        self.start_tick(release_ns);
        self.complete_tick();
    }

    /// Runs `steps` ticks (or until a stop request) and returns how the run ended.
    ///
    /// In real time, when physics wakes a whole period or more after a release (the VM stalled
    /// it, or it was stopped), it does not run the missed ticks back to back: that would hand the
    /// agents a burst of measurements of a past that is gone. It coasts them instead (the world
    /// moves on under the inputs applied last, as a real one would while its simulator stalls)
    /// and resumes at the current release; the stall is counted as physics's, not the agents'.
    pub fn run(&mut self, steps: u64) -> RunStatus {
        // The first release one period ahead, so every agent is idle in its wait.
        let start = now_ns() + self.period_ns;
        let mut k = 0;
        while k < steps {
            if swarm_runtime::signals::stop_requested() {
                return RunStatus::Stopped;
            }
            let release = match self.pacing {
                Pacing::Realtime { spin_ns, .. } => {
                    let release = start + k * self.period_ns;
                    wait_for_release(release, spin_ns);
                    let woke = now_ns();
                    let late = woke.saturating_sub(release);
                    let behind = (late / self.period_ns).min(steps - k - 1);
                    if behind > 0 {
                        self.counts.stalls += 1;
                        self.counts.stalled_ticks += behind;
                        self.counts.max_stall_ns = self.counts.max_stall_ns.max(late);
                        for j in 0..behind {
                            // Its histograms still count it: late by the stall.
                            let missed = start + (k + j) * self.period_ns;
                            self.source.latency.record_tick(missed, woke, woke);
                            let late = woke - missed;
                            let tick = self.pipeline.world().tick();
                            self.pipeline.coast_tick(&mut self.recording, late);
                            self.liveness.record(tick, self.pipeline.timing());
                            self.counts.ticks += 1;
                        }
                        k += behind;
                    }
                    start + k * self.period_ns
                }
                Pacing::Lockstep { .. } => now_ns(),
            };
            self.tick(release);
            k += 1;
        }
        RunStatus::Completed
    }

    /// Records the final state and returns the recorder's outputs with every count; an error
    /// only when the recorder thread died and took the summary with it.
    pub fn finish(mut self) -> Result<Finished, RecordingError> {
        let book = self.pipeline.finish(&mut self.recording);
        let frames_dropped = self.recording.dropped;
        let recorded = self.recording.finish()?;
        let board = self.liveness;
        board.advance();
        if let Pacing::Realtime { deadline_ns, .. } = self.pacing {
            self.source.collect_stragglers(deadline_ns.max(20_000_000));
        }
        self.source.misses.finish();
        let misses_error = self.miss_log.map(MissLog::finish).and_then(Result::err);
        board.advance();
        let latency_stamps_dropped = self.source.latency.dropped;
        let latency = self.source.latency.finish();
        board.advance();
        Ok(Finished {
            summary: recorded.summary,
            series: recorded.series,
            recording_error: recorded.csv_error,
            misses_error,
            flight: recorded.flight,
            counts: LoopCounts {
                overruns: self.source.counts.overruns,
                ipc_errors: self.source.counts.ipc_errors,
                unnotified_commands: self.source.counts.unnotified_commands,
                frames_dropped,
                miss_records_dropped: self.source.misses.dropped,
                latency_stamps_dropped,
                ..self.counts
            },
            book,
            latency,
            liveness: board,
            liveness_writer: self.liveness_writer,
        })
    }
}

/// What a finished loop hands over.
pub struct Finished {
    pub summary: RunSummary,
    pub series: TimeSeries,
    /// Why the recording (the streamed `timeseries.csv`) is incomplete, if it is.
    pub recording_error: Option<RecordingError>,
    /// How `recording.mcap` went, when the run was recorded.
    pub flight: Option<(RecordingStats, Option<FlightError>)>,
    /// Why `misses.csv` is incomplete, if it is (the run goes on without it).
    pub misses_error: Option<std::io::Error>,
    pub counts: LoopCounts,
    pub book: CommandBook,
    pub latency: LatencyRecorder,
    /// Still published, so the supervisor sees the last stages of finishing move.
    pub liveness: Arc<LivenessBoard>,
    pub liveness_writer: Option<LivenessWriter>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_spun_release_never_comes_early() {
        for spin_ns in [0, 200_000] {
            let release = now_ns() + 2_000_000;
            wait_for_release(release, spin_ns);
            assert!(now_ns() >= release, "spin {spin_ns} ns");
        }
    }
}
