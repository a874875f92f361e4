//! An agent process's work: host one or more agents' controllers, each on its own
//! measurement and command services. On every wake-up it runs each hosted controller on its
//! newest measurement, publishes the commands in place in shared memory (zero copy), then
//! tells physics its commands are out. The per-wake path does not allocate.

use formation_controller::{
    formation_controller, Controller, ControllerConfig, ControllerError, NullController,
};
use iceoryx2::prelude::EventId;
use std::time::Duration;
use swarm_model::Scenario;
use swarm_runtime::clock::now_ns;
use swarm_runtime::ipc::{
    self, open_with_retry, CommandPublisher, CommandService, EventListener, EventNotifier,
    EventService, IpcError, MeasurementService, MeasurementSubscriber, RunServices,
};

struct HostedAgent {
    controller: Box<dyn Controller>,
    measurements: MeasurementSubscriber,
    commands: CommandPublisher,
    /// Steps this controller has taken: each command's `sequence`, so a command lost after its
    /// step shows as a gap.
    steps: u64,
    _services: (MeasurementService, CommandService),
}

/// Counters of one agent process.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct HostCounts {
    pub wakeups: u64,
    /// Commands published.
    pub commands: u64,
    /// Measurements overtaken by a newer one before the agent read them.
    pub skipped_measurements: u64,
    pub ipc_errors: u64,
}

/// Why an agent process could not start.
#[derive(Debug, thiserror::Error)]
pub enum HostError {
    #[error(transparent)]
    Ipc(#[from] IpcError),
    #[error(transparent)]
    Controller(#[from] ControllerError),
}

pub struct AgentHost {
    host: usize,
    agents: Vec<HostedAgent>,
    wake: EventListener,
    ready: EventNotifier,
    pub counts: HostCounts,
    _events: (EventService, EventService),
    // Dropped last: every port above belongs to it.
    _node: ipc::IpcNode,
}

impl AgentHost {
    /// Opens the services of agent process `host` (the agents at `indices` of the scenario),
    /// waiting up to `timeout` for physics to create them.
    pub fn connect(
        scenario: &Scenario,
        services: &RunServices,
        host: usize,
        indices: std::ops::Range<usize>,
        null_controller: bool,
        timeout: Duration,
    ) -> Result<AgentHost, HostError> {
        let node = ipc::create_node(&format!("agents-{host}"))?;
        let mut agents = Vec::with_capacity(indices.len());
        for i in indices {
            let config = ControllerConfig::from_scenario(scenario, i)?;
            let id = config.id;
            let controller: Box<dyn Controller> = if null_controller {
                Box::new(NullController::new(id))
            } else {
                formation_controller(&config)?
            };
            let m = open_with_retry(timeout, || services.measurement(&node, id, false))?;
            let c = open_with_retry(timeout, || services.command(&node, id, false))?;
            let measurements = m.subscriber_builder().create().map_err(IpcError::port(
                "measurement subscriber",
                format!("agent {id}"),
            ))?;
            let commands = c
                .publisher_builder()
                .create()
                .map_err(IpcError::port("command publisher", format!("agent {id}")))?;
            agents.push(HostedAgent {
                controller,
                measurements,
                commands,
                steps: 0,
                _services: (m, c),
            });
        }
        let wake_service = open_with_retry(timeout, || services.wake(&node, host, false))?;
        let ready_service = open_with_retry(timeout, || services.commands_ready(&node, false))?;
        let wake = wake_service
            .listener_builder()
            .create()
            .map_err(IpcError::port(
                "wake listener",
                format!("agent process {host}"),
            ))?;
        let ready = ready_service
            .notifier_builder()
            .create()
            .map_err(IpcError::port(
                "commands-ready notifier",
                format!("agent process {host}"),
            ))?;
        Ok(AgentHost {
            host,
            agents,
            wake,
            ready,
            counts: HostCounts::default(),
            _events: (wake_service, ready_service),
            _node: node,
        })
    }

    /// Waits up to `timeout` for a wake-up, then answers every hosted agent's newest
    /// measurement. Returns how many commands it published.
    pub fn serve_once(&mut self, timeout: Duration) -> usize {
        match self.wake.timed_wait(|_| {}, timeout) {
            Ok(0) => {}
            Ok(_) => self.counts.wakeups += 1,
            // A stop signal interrupts the wait; that is no IPC failure.
            Err(_) if swarm_runtime::signals::stop_requested() => {}
            Err(_) => self.counts.ipc_errors += 1,
        }
        let mut sent = 0;
        for agent in &mut self.agents {
            let mut newest = None;
            loop {
                match agent.measurements.receive() {
                    Ok(Some(sample)) => {
                        if newest.is_some() {
                            self.counts.skipped_measurements += 1;
                        }
                        // Assigning drops the older sample, so at most two are borrowed.
                        newest = Some(sample);
                    }
                    Ok(None) => break,
                    Err(_) => {
                        self.counts.ipc_errors += 1;
                        break;
                    }
                }
            }
            let Some(measurement) = newest else { continue };
            let started = now_ns();
            let Ok(mut sample) = agent.commands.loan() else {
                self.counts.ipc_errors += 1;
                continue;
            };
            let command = &mut sample.payload_mut().0;
            agent.controller.step(&measurement.payload().0, command);
            agent.steps += 1;
            command.sequence = agent.steps;
            command.measurement_published_ns = measurement.published_ns;
            command.woke_ns = started;
            command.sent_ns = now_ns();
            drop(measurement);
            if sample.send().is_err() {
                self.counts.ipc_errors += 1;
                continue;
            }
            sent += 1;
        }
        if sent > 0 {
            self.counts.commands += sent as u64;
            if self
                .ready
                .notify_with_custom_event_id(EventId::new(self.host))
                .is_err()
            {
                self.counts.ipc_errors += 1;
            }
        }
        sent
    }
}
