//! The physics process's loop: each tick sense, publish every agent's measurement, wake the
//! agent processes, collect this tick's commands until the deadline (or, in lockstep, until
//! all are in), settle misses, record, integrate. The per-tick path does not allocate.

pub mod commands;
pub mod latency;
pub mod ports;
pub mod recording;
mod result;
pub mod telemetry;

use crate::world::World;
use commands::CommandBook;
use latency::LatencyRecorder;
use ports::PhysicsPorts;
use recording::RecordingLink;
pub use result::{PhysicsResult, RunStatus};
use std::time::Duration;
use swarm_model::clock::{now_ns, sleep_until_ns};
use swarm_model::ipc::host_agents;
use swarm_model::Scenario;

/// How ticks are paced.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Pacing {
    /// Wall-clock ticks at the scenario's rate; commands count only until the deadline.
    Realtime {
        /// After the scheduled release.
        deadline_ns: u64,
    },
    /// Every tick waits for every command, as fast as the processes allow. An agent that does
    /// not answer within `timeout_ns` misses the tick.
    Lockstep { timeout_ns: u64 },
}

/// Counters of the loop itself.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LoopCounts {
    pub ticks: u64,
    /// Ticks that started after the next tick's scheduled release.
    pub overruns: u64,
    /// iceoryx2 loan, send, receive or notify calls that failed.
    pub ipc_errors: u64,
    /// Ticks the recorder could not take (real-time mode, recorder behind).
    pub frames_dropped: u64,
}

pub struct PhysicsLoop {
    world: World,
    ports: PhysicsPorts,
    pub book: CommandBook,
    pub latency: LatencyRecorder,
    recording: RecordingLink,
    /// Agent index ranges of each agent process.
    hosts: Vec<std::ops::Range<usize>>,
    woken_hosts: Vec<bool>,
    /// This tick's control-loop latency per agent (0: none accepted) and its timing.
    tick_loop_ns: Vec<u64>,
    timing: crate::TickTiming,
    pacing: Pacing,
    period_ns: u64,
    pub counts: LoopCounts,
}

impl PhysicsLoop {
    pub fn new(
        scenario: &Scenario,
        ports: PhysicsPorts,
        agents_per_process: usize,
        pacing: Pacing,
        safe_stop_after: u32,
        telemetry: Option<telemetry::TelemetryConfig>,
        csv: Option<std::path::PathBuf>,
    ) -> Self {
        let n = scenario.agents.len();
        let hosts: Vec<_> = (0..ports.wake.len())
            .map(|h| host_agents(n, agents_per_process, h))
            .collect();
        PhysicsLoop {
            world: World::new(scenario),
            book: CommandBook::new(scenario, safe_stop_after),
            latency: LatencyRecorder::new(&scenario.ids()),
            recording: RecordingLink::start(scenario, telemetry, csv),
            tick_loop_ns: vec![0; n],
            timing: crate::TickTiming::default(),
            woken_hosts: vec![false; hosts.len()],
            hosts,
            ports,
            pacing,
            period_ns: (scenario.simulation.dt * 1e9).round() as u64,
            counts: LoopCounts::default(),
        }
    }

    /// See [`PhysicsPorts::wait_for_agents`].
    pub fn wait_for_agents(
        &self,
        ids: &[u32],
        host_of: &[usize],
        timeout: Duration,
        stop: impl Fn() -> bool,
    ) -> Result<(), ports::ConnectTimeout> {
        self.ports.wait_for_agents(ids, host_of, timeout, stop)
    }

    /// Senses and publishes every agent's measurement, each agent process woken as soon as its
    /// own measurements are out.
    pub fn publish(&mut self, release_ns: u64) {
        for (h, range) in self.hosts.iter().enumerate() {
            for a in range.clone() {
                let Ok(mut sample) = self.ports.measurements[a].loan() else {
                    self.counts.ipc_errors += 1;
                    continue;
                };
                let m = sample.payload_mut();
                self.world.sense(a, m);
                m.release_ns = release_ns;
                m.published_ns = now_ns();
                if sample.send().is_err() {
                    self.counts.ipc_errors += 1;
                }
            }
            if self.ports.wake[h].notify().is_err() {
                self.counts.ipc_errors += 1;
            }
        }
    }

    /// Reads the command ports of the agent processes that notified. Returns how many of this
    /// tick's commands were accepted.
    fn drain(&mut self, all: bool) -> usize {
        let tick = self.world.tick();
        let t = self.world.time();
        let mut accepted = 0;
        for (h, range) in self.hosts.iter().enumerate() {
            if !all && !self.woken_hosts[h] {
                continue;
            }
            self.woken_hosts[h] = false;
            for a in range.clone() {
                loop {
                    match self.ports.commands[a].receive() {
                        Ok(Some(sample)) => {
                            let received = now_ns();
                            if self.book.offer(a, tick, t, &sample) {
                                self.tick_loop_ns[a] =
                                    self.latency.record_command(a, &sample, received);
                                accepted += 1;
                            }
                        }
                        Ok(None) => break,
                        Err(_) => {
                            self.counts.ipc_errors += 1;
                            break;
                        }
                    }
                }
            }
        }
        accepted
    }

    fn expected(&self) -> usize {
        (0..self.world.len())
            .filter(|&a| !self.book.has_fresh(a) && self.book.is_expected(a))
            .count()
    }

    /// Collects this tick's commands until all expected ones are in or `until_ns` passes.
    /// Returns when collection ended.
    pub fn collect(&mut self, until_ns: u64) -> u64 {
        // Commands may have arrived before any notification was read (or from a previous
        // tick's late replies): read every port once.
        self.drain(true);
        let mut pending = self.expected();
        loop {
            let now = now_ns();
            if pending == 0 || now >= until_ns {
                return now;
            }
            let woken = &mut self.woken_hosts;
            let waited = self.ports.commands_ready.timed_wait(
                |event| {
                    if let Some(w) = woken.get_mut(event.id.as_value()) {
                        *w = true;
                    }
                },
                Duration::from_nanos(until_ns - now),
            );
            if waited.is_err() {
                self.counts.ipc_errors += 1;
            }
            self.drain(false);
            pending = self.expected();
            if swarm_model::signals::stop_requested() {
                return now_ns();
            }
        }
    }

    /// Decides the inputs, records the tick and integrates one step.
    pub fn settle_and_step(&mut self) {
        let tick = self.world.tick();
        let t = self.world.time();
        self.timing.misses = (0..self.world.len())
            .filter(|&a| !self.book.has_fresh(a))
            .count() as u32;
        self.book.settle(tick, t, self.world.bodies());
        let wait = matches!(self.pacing, Pacing::Lockstep { .. });
        self.recording.record(
            &self.world,
            Some(self.book.held()),
            Some((&self.timing, &self.tick_loop_ns)),
            wait,
        );
        self.world.step(self.book.inputs());
        self.counts.ticks += 1;
    }

    /// The first half of a tick released at `release_ns`: publish every measurement.
    /// Returns when the tick actually started.
    pub fn start_tick(&mut self, release_ns: u64) -> u64 {
        self.book.begin_tick();
        self.tick_loop_ns.fill(0);
        let started = now_ns();
        if started > release_ns + self.period_ns {
            self.counts.overruns += 1;
        }
        self.publish(release_ns);
        started
    }

    /// The second half: collect the commands (until the deadline, or in lockstep until all
    /// are in), record the timing, settle, record and integrate.
    pub fn complete_tick(&mut self, release_ns: u64, started_ns: u64) {
        let until = match self.pacing {
            Pacing::Realtime { deadline_ns } => release_ns + deadline_ns,
            Pacing::Lockstep { timeout_ns } => started_ns + timeout_ns,
        };
        let complete = self.collect(until);
        self.latency.record_tick(release_ns, started_ns, complete);
        self.timing.tick_latency_ns = complete.saturating_sub(release_ns);
        self.settle_and_step();
    }

    /// One whole tick released at `release_ns`.
    pub fn tick(&mut self, release_ns: u64) {
        let started = self.start_tick(release_ns);
        self.complete_tick(release_ns, started);
    }

    /// Runs `steps` ticks (or until a stop request) and returns how the run ended.
    pub fn run(&mut self, steps: u64) -> RunStatus {
        // The first release one period ahead, so every agent is idle in its wait.
        let start = now_ns() + self.period_ns;
        for k in 0..steps {
            if swarm_model::signals::stop_requested() {
                return RunStatus::Stopped;
            }
            let release = match self.pacing {
                Pacing::Realtime { .. } => {
                    let release = start + k * self.period_ns;
                    sleep_until_ns(release);
                    release
                }
                Pacing::Lockstep { .. } => now_ns(),
            };
            self.tick(release);
        }
        RunStatus::Completed
    }

    /// Records the final state and returns the recorder's outputs.
    pub fn finish(mut self) -> Finished {
        self.recording.record(&self.world, None, None, true);
        self.counts.frames_dropped = self.recording.dropped;
        let (summary, series, csv_error) = self.recording.finish();
        Finished {
            summary,
            series,
            csv_error,
            counts: self.counts,
            book: self.book,
            latency: self.latency,
        }
    }
}

/// What a finished loop hands over.
pub struct Finished {
    pub summary: crate::RunSummary,
    pub series: crate::TimeSeries,
    /// Why `timeseries.csv` could not be written, when it was streamed.
    pub csv_error: Option<String>,
    pub counts: LoopCounts,
    pub book: CommandBook,
    pub latency: LatencyRecorder,
}
