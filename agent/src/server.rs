//! An agent process's work: run one or more agents' controllers, fed by the process's
//! measurement batch and answering in its command batch. On every wake-up it runs each hosted
//! controller on its measurement of the newest batch, writes the commands in place in shared
//! memory (zero copy), publishes them as one batch, then tells physics its commands are out.
//! The per-wake path does not allocate.

use crate::factory::{BuildError, ControllerFactory};
use formation_controller::Controller;
use iceoryx2::prelude::EventId;
use std::borrow::Borrow;
use std::time::Duration;
use swarm_model::messages::{Command, Measurement, MESSAGE_FORMAT_VERSION, WARM_UP_TICK};
use swarm_model::Scenario;
use swarm_runtime::clock::now_ns;
use swarm_runtime::ipc::{
    self, open_with_retry, CommandPublisher, CommandService, EventListener, EventNotifier,
    EventService, IpcError, MeasurementService, MeasurementSubscriber, RunServices,
};

struct ServedAgent {
    controller: Box<dyn Controller>,
    /// Steps this controller has taken: each command's `sequence`, so a command lost after its
    /// step shows as a gap.
    steps: u64,
}

/// Counters of one agent process.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ServeCounts {
    pub wakeups: u64,
    /// Commands published.
    pub commands: u64,
    /// Measurements overtaken by a newer one before the agent read them (a whole batch's).
    pub skipped_measurements: u64,
    pub ipc_errors: u64,
    /// Measurement batches found after a wait that ended at its timeout, with no wake-up:
    /// physics published them, and their notification never came (see [`wake_timeout`]).
    #[serde(default)]
    pub lost_wakeups: u64,
}

/// How long an agent process waits for a wake-up before it looks for a measurement anyway:
/// two of the scenario's periods, at least 1 ms and at most 100 ms (which also bounds how long
/// a stop request waits to be seen).
///
/// A wake-up that does not come must not look like a hang. Agent processes have been found
/// asleep on their wake socket for longer than the hang threshold (40 ms at 1 kHz) while physics
/// reported every notification sent, a few times an hour on a loaded 2-core VM, and killed as
/// hung; how iceoryx2's event (0.10) drops such a wake-up is not established. Waiting at most two
/// periods bounds the cost of one to a tick or two, counted as `lost_wakeups`. (With the
/// `semaphore-event` variant the agent blocks instead, as that event's timed wait polls; a lost
/// wake-up there is found by the supervisor.)
pub fn wake_timeout(period: Duration) -> Duration {
    (2 * period).clamp(Duration::from_millis(1), Duration::from_millis(100))
}

/// Why an agent process could not start.
#[derive(Debug, thiserror::Error)]
pub enum ServerError {
    #[error(transparent)]
    Ipc(#[from] IpcError),
    #[error(transparent)]
    Controller(#[from] BuildError),
}

/// The controllers one agent process runs, and how they answer a batch: the same for an
/// agent process on iceoryx2 and for agents served over a network link (the `bridge` crate).
pub struct ProcessControllers {
    agents: Vec<ServedAgent>,
}

impl ProcessControllers {
    /// The controllers `factory` builds for the agents at `indices` of the scenario.
    pub fn build(
        scenario: &Scenario,
        indices: std::ops::Range<usize>,
        factory: &dyn ControllerFactory,
    ) -> Result<ProcessControllers, BuildError> {
        let mut agents = Vec::with_capacity(indices.len());
        for i in indices {
            agents.push(ServedAgent {
                controller: factory.build(scenario, i)?,
                steps: 0,
            });
        }
        Ok(ProcessControllers { agents })
    }

    pub fn len(&self) -> usize {
        self.agents.len()
    }

    pub fn is_empty(&self) -> bool {
        self.agents.is_empty()
    }

    /// Answers one batch: each controller steps on its measurement and writes its command in
    /// place, stamped with its sequence and its own clock's wake and send times. A warm-up
    /// batch is answered without stepping. Returns the commands that count (0 for a warm-up).
    /// Does not allocate.
    pub fn answer<'a, M: Borrow<Measurement>>(
        &mut self,
        measurements: &[M],
        commands: impl Iterator<Item = &'a mut Command>,
    ) -> usize {
        let warm_up = measurements
            .first()
            .is_some_and(|m| m.borrow().tick == WARM_UP_TICK);
        for ((agent, measurement), command) in
            self.agents.iter_mut().zip(measurements).zip(commands)
        {
            let measurement = measurement.borrow();
            if warm_up {
                *command = Command {
                    format_version: MESSAGE_FORMAT_VERSION,
                    agent_id: measurement.agent_id,
                    tick: WARM_UP_TICK,
                    ..Command::default()
                };
                continue;
            }
            let started = now_ns();
            agent.controller.step(measurement, command);
            agent.steps += 1;
            command.sequence = agent.steps;
            command.measurement_published_ns = measurement.published_ns;
            command.woke_ns = started;
            command.sent_ns = now_ns();
        }
        if warm_up {
            0
        } else {
            self.agents.len()
        }
    }
}

pub struct AgentServer {
    process: usize,
    agents: ProcessControllers,
    measurements: MeasurementSubscriber,
    commands: CommandPublisher,
    wake: EventListener,
    ready: EventNotifier,
    pub counts: ServeCounts,
    _services: (MeasurementService, CommandService),
    _events: (EventService, EventService),
    // Dropped last: every port above belongs to it.
    _node: ipc::IpcNode,
}

impl AgentServer {
    /// Opens the services of agent process `process` (the agents at `indices` of the scenario),
    /// waiting up to `timeout` for physics to create them.
    pub fn connect(
        scenario: &Scenario,
        services: &RunServices,
        process: usize,
        indices: std::ops::Range<usize>,
        factory: &dyn ControllerFactory,
        timeout: Duration,
    ) -> Result<AgentServer, ServerError> {
        let node = services.create_node(&format!("agents-{process}"))?;
        let agents = ProcessControllers::build(scenario, indices, factory)?;
        let m = open_with_retry(timeout, || services.measurements(&node, process, false))?;
        let c = open_with_retry(timeout, || services.commands(&node, process, false))?;
        let measurements = m.subscriber_builder().create().map_err(IpcError::port(
            "measurement subscriber",
            format!("agent process {process}"),
        ))?;
        let commands = ipc::batch_publisher(&c, "command publisher", process, agents.len())?;
        let wake_service = open_with_retry(timeout, || services.wake(&node, process, false))?;
        let ready_service = open_with_retry(timeout, || services.commands_ready(&node, false))?;
        let wake = wake_service
            .listener_builder()
            .create()
            .map_err(IpcError::port(
                "wake listener",
                format!("agent process {process}"),
            ))?;
        let ready = ready_service
            .notifier_builder()
            .create()
            .map_err(IpcError::port(
                "commands-ready notifier",
                format!("agent process {process}"),
            ))?;
        Ok(AgentServer {
            process,
            agents,
            measurements,
            commands,
            wake,
            ready,
            counts: ServeCounts::default(),
            _services: (m, c),
            _events: (wake_service, ready_service),
            _node: node,
        })
    }

    /// Waits up to `timeout` for a wake-up, then answers every hosted agent's newest
    /// measurement. Returns how many commands it published.
    pub fn serve_once(&mut self, timeout: Duration) -> usize {
        // An agent waits for physics with no deadline of its own: where a timed wait would
        // poll, it blocks (a stop signal still interrupts it).
        let waited = if ipc::TIMED_WAIT_POLLS {
            self.wake.blocking_wait(|_| {})
        } else {
            ipc::wait_for_notifications(&self.wake, timeout, |_| {})
        };
        let timed_out = matches!(waited, Ok(0));
        match waited {
            Ok(0) => {}
            Ok(_) => self.counts.wakeups += 1,
            // A stop signal interrupts the wait; that is no IPC failure.
            Err(_) if swarm_runtime::signals::stop_requested() => {}
            Err(_) => self.counts.ipc_errors += 1,
        }
        let mut newest = None;
        loop {
            match self.measurements.receive() {
                Ok(Some(batch)) => {
                    if newest.is_some() {
                        self.counts.skipped_measurements += self.agents.len() as u64;
                    }
                    // Assigning drops the older batch, so at most two are borrowed.
                    newest = Some(batch);
                }
                Ok(None) => break,
                Err(_) => {
                    self.counts.ipc_errors += 1;
                    break;
                }
            }
        }
        let Some(batch) = newest else { return 0 };
        if timed_out {
            self.counts.lost_wakeups += 1;
        }
        let measurements = batch.payload();
        if measurements.len() != self.agents.len() {
            // Physics sizes every batch for this process; another length is no batch of ours.
            self.counts.ipc_errors += 1;
            return 0;
        }
        let Ok(mut answers) = self.commands.loan_slice(self.agents.len()) else {
            self.counts.ipc_errors += 1;
            return 0;
        };
        let sent = self.agents.answer(
            measurements,
            answers.payload_mut().iter_mut().map(|c| &mut c.0),
        );
        drop(batch);
        if answers.send().is_err() {
            self.counts.ipc_errors += 1;
            return 0;
        }
        self.counts.commands += sent as u64;
        if self
            .ready
            .notify_with_custom_event_id(EventId::new(self.process))
            .is_err()
        {
            self.counts.ipc_errors += 1;
        }
        sent
    }
}
