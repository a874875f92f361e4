//! The agent processes as the pipeline's [`CommandSource`]: each process's measurements sensed
//! straight into one loaned iceoryx2 batch and published, the process woken as soon as its batch
//! is out; command batches read from the processes that notified, until every expected command
//! is in or the deadline passes. Every timestamp of the control loop is taken here, on physics's
//! clock. The per-tick path does not allocate.

use crate::latency::LatencyStamps;
use crate::misses::{MissRecord, MissTracker};
use crate::pacing::Pacing;
use crate::ports::PhysicsPorts;
use iceoryx2::port::LoanError;
use iceoryx2::sample_mut::SampleMut;
use std::ops::Range;
use swarm_model::messages::{Measurement, WARM_UP_TICK};
use swarm_runtime::clock::now_ns;
use swarm_runtime::ipc::{
    listener_timeout, process_agents, wait_for_notifications, Ipc, MeasurementPublisher,
};
use swarm_runtime::payload::MeasurementPayload;
use swarm_world::{CommandSource, Inbox, Rejection, TickTiming, World};

/// Counters of the transport.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SourceCounts {
    /// Ticks that started after the next tick's scheduled release.
    pub overruns: u64,
    /// iceoryx2 loan, send, receive, notify or wait calls that failed.
    pub ipc_errors: u64,
    /// Commands found in their ports at the deadline with no notification read for them.
    pub unnotified_commands: u64,
}

pub struct IpcCommandSource {
    ports: PhysicsPorts,
    /// The control loop's timestamps, binned off the tick.
    pub latency: LatencyStamps,
    /// Agent index ranges of each agent process.
    processes: Vec<Range<usize>>,
    woken_processes: Vec<bool>,
    pacing: Pacing,
    period_ns: u64,
    release_ns: u64,
    started_ns: u64,
    /// When each agent's measurement went out this tick (0: it did not).
    published_ns: Vec<u64>,
    /// Whether an IPC call for each agent process failed this tick.
    process_ipc_error: Vec<bool>,
    /// Where each measurement is sensed before it is copied into its loaned slot.
    scratch: Measurement,
    /// Every missed agent-tick, until its answer explains it.
    pub misses: MissTracker,
    pub counts: SourceCounts,
}

impl IpcCommandSource {
    pub fn new(
        ports: PhysicsPorts,
        ids: &[u32],
        agents_per_process: usize,
        pacing: Pacing,
        period_ns: u64,
        misses: Option<crossbeam::channel::Sender<MissRecord>>,
    ) -> std::io::Result<IpcCommandSource> {
        let processes: Vec<Range<usize>> = (0..ports.wake.len())
            .map(|h| process_agents(ids.len(), agents_per_process, h))
            .collect();
        Ok(IpcCommandSource {
            ports,
            latency: LatencyStamps::start(ids)?,
            woken_processes: vec![false; processes.len()],
            process_ipc_error: vec![false; processes.len()],
            scratch: Measurement::default(),
            processes,
            pacing,
            period_ns,
            release_ns: 0,
            started_ns: 0,
            published_ns: vec![0; ids.len()],
            misses: MissTracker::new(ids, misses),
            counts: SourceCounts::default(),
        })
    }

    pub fn ports(&self) -> &PhysicsPorts {
        &self.ports
    }

    /// Reads the command batches of the agent processes that notified (or of all). Returns
    /// how many of this tick's commands were accepted.
    fn drain(&mut self, inbox: &mut Inbox<'_>, timing: &mut TickTiming, all: bool) -> usize {
        let mut accepted = 0;
        for (h, range) in self.processes.iter().enumerate() {
            if !all && !self.woken_processes[h] {
                continue;
            }
            self.woken_processes[h] = false;
            loop {
                match self.ports.commands[h].receive() {
                    Ok(Some(batch)) => {
                        let received = now_ns();
                        // The process steps its controllers in slot order from its wake-up.
                        let process_woke = batch.payload().first().map_or(0, |c| c.woke_ns);
                        // Slot k is the process's k-th agent; a command in the wrong slot is
                        // refused by the inbox's agent check, as a wrong agent.
                        for (a, command) in range.clone().zip(batch.payload()) {
                            if command.tick == WARM_UP_TICK {
                                continue;
                            }
                            let verdict = inbox.offer_with_verdict(a, command, received);
                            self.misses
                                .on_command(a, command, verdict, received, process_woke);
                            match verdict {
                                Ok(()) => {
                                    timing.control_loop_ns[a] =
                                        self.latency.record_command(a, command, received);
                                    timing.accepted_ns[a] = received;
                                    accepted += 1;
                                }
                                Err(Rejection::Stale) => timing.late_ns[a] = received,
                                Err(_) => {}
                            }
                        }
                    }
                    Ok(None) => break,
                    Err(_) => {
                        self.counts.ipc_errors += 1;
                        self.process_ipc_error[h] = true;
                        break;
                    }
                }
            }
        }
        accepted
    }

    /// One warm-up exchange before the first release: every agent process gets a batch of
    /// [`WARM_UP_TICK`] measurements and answers it without stepping a controller. True when
    /// every process answered within `timeout_ns`. Nothing is counted or recorded.
    pub fn warm_up(&mut self, world: &World, timeout_ns: u64) -> bool {
        let mut answered = vec![false; self.processes.len()];
        for (h, range) in self.processes.iter().enumerate() {
            let publisher = &self.ports.measurements[h];
            let sensed = sensed_batch(publisher, &mut self.scratch, world, range, |m| {
                m.tick = WARM_UP_TICK;
            });
            let Ok(batch) = sensed else {
                answered[h] = true;
                continue;
            };
            if batch.send().is_err() || self.ports.wake[h].notify().is_err() {
                answered[h] = true;
            }
        }
        let until = now_ns() + timeout_ns;
        while answered.contains(&false) && now_ns() < until {
            for (h, done) in answered.iter_mut().enumerate() {
                while let Ok(Some(batch)) = self.ports.commands[h].receive() {
                    *done |= batch.payload().iter().all(|c| c.tick == WARM_UP_TICK);
                }
            }
            if let Some(timeout) = listener_timeout(until.saturating_sub(now_ns())) {
                let timeout = timeout.min(std::time::Duration::from_millis(1));
                let _ = wait_for_notifications(&self.ports.commands_ready, timeout, |_| {});
            }
        }
        !answered.contains(&false)
    }

    /// After the last tick: waits `wait_ns` for the answers still on their way and hands them to
    /// the miss tracker (they are late by now), so a miss of the last ticks is explained too.
    pub fn collect_stragglers(&mut self, wait_ns: u64) {
        std::thread::sleep(std::time::Duration::from_nanos(wait_ns));
        for (h, range) in self.processes.iter().enumerate() {
            while let Ok(Some(batch)) = self.ports.commands[h].receive() {
                let received = now_ns();
                let process_woke = batch.payload().first().map_or(0, |c| c.woke_ns);
                for (a, command) in range.clone().zip(batch.payload()) {
                    if command.tick != WARM_UP_TICK {
                        let stale = Err(Rejection::Stale);
                        self.misses
                            .on_command(a, command, stale, received, process_woke);
                    }
                }
            }
        }
    }
}

/// The measurements of the agents `range` in one batch loaned from `publisher`, each finished
/// by `finish`. Each is sensed into `scratch`, which stays in the cache, and copied in whole: one
/// pass of writes over the shared memory, where a loan of defaults to sense into is two.
fn sensed_batch(
    publisher: &MeasurementPublisher,
    scratch: &mut Measurement,
    world: &World,
    range: &Range<usize>,
    finish: impl Fn(&mut Measurement),
) -> Result<SampleMut<Ipc, [MeasurementPayload], ()>, LoanError> {
    let batch = publisher.loan_slice_uninit(range.len())?;
    Ok(batch.write_from_fn(|k| {
        world.sense(range.start + k, scratch);
        finish(scratch);
        MeasurementPayload(*scratch)
    }))
}

impl CommandSource for IpcCommandSource {
    fn deliver(&mut self, world: &World, release_ns: u64) {
        let started = now_ns();
        if started > release_ns + self.period_ns {
            self.counts.overruns += 1;
        }
        self.release_ns = release_ns;
        self.started_ns = started;
        self.process_ipc_error.fill(false);
        for (h, range) in self.processes.iter().enumerate() {
            let publisher = &self.ports.measurements[h];
            let sensed = sensed_batch(publisher, &mut self.scratch, world, range, |m| {
                m.release_ns = release_ns;
            });
            let Ok(mut batch) = sensed else {
                self.counts.ipc_errors += 1;
                self.process_ipc_error[h] = true;
                self.published_ns[range.clone()].fill(0);
                continue;
            };
            let slots = batch.payload_mut();
            // The batch goes out at once: every measurement in it is published now.
            let published = now_ns();
            for slot in slots.iter_mut() {
                slot.published_ns = published;
            }
            let sent = batch.send().is_ok();
            self.published_ns[range.clone()].fill(if sent { published } else { 0 });
            if !sent {
                self.counts.ipc_errors += 1;
            }
            if self.ports.wake[h].notify().is_err() {
                self.counts.ipc_errors += 1;
                self.process_ipc_error[h] = true;
            }
            self.process_ipc_error[h] |= !sent;
        }
    }

    /// Until every expected command is in, or the deadline: in real time `release + deadline`,
    /// in lockstep `start + timeout`.
    fn collect(&mut self, inbox: &mut Inbox<'_>, timing: &mut TickTiming) {
        let until_ns = match self.pacing {
            Pacing::Realtime { deadline_ns, .. } => self.release_ns.saturating_add(deadline_ns),
            Pacing::Lockstep { timeout_ns } => self.started_ns.saturating_add(timeout_ns),
        };
        // Commands may have arrived before any notification was read (or from a previous
        // tick's late replies): read every port once.
        self.drain(inbox, timing, true);
        let complete = loop {
            let now = now_ns();
            if inbox.pending() == 0 || now >= until_ns {
                break now;
            }
            let Some(timeout) = listener_timeout(until_ns - now) else {
                break now;
            };
            let woken = &mut self.woken_processes;
            let waited = wait_for_notifications(&self.ports.commands_ready, timeout, |event| {
                if let Some(w) = woken.get_mut(event.id.as_value()) {
                    *w = true;
                }
            });
            if waited.is_err() && !swarm_runtime::signals::stop_requested() {
                self.counts.ipc_errors += 1;
            }
            self.drain(inbox, timing, false);
            if swarm_runtime::signals::stop_requested() {
                break now_ns();
            }
        };
        // A command can be in its port with its notification not read: sent as the wait ended,
        // or a wake-up that did not come. Read every port once more before calling anyone
        // missing.
        if inbox.pending() > 0 {
            self.counts.unnotified_commands += self.drain(inbox, timing, true) as u64;
        }
        self.latency
            .record_tick(self.release_ns, self.started_ns, complete);
        let (tick, release) = (inbox.tick(), self.release_ns);
        for (h, range) in self.processes.iter().enumerate() {
            for a in range.clone().filter(|&a| timing.accepted_ns[a] == 0) {
                let (published, error) = (self.published_ns[a], self.process_ipc_error[h]);
                self.misses
                    .on_miss(a, tick, release, published, until_ns, error);
            }
        }
        timing.tick_latency_ns = complete.saturating_sub(self.release_ns);
        timing.release_ns = self.release_ns;
        timing.published_ns.copy_from_slice(&self.published_ns);
    }
}
