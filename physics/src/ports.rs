//! Physics's side of the run's services: it creates every service (sized from the swarm),
//! then waits until each agent process has connected its ports.

use iceoryx2::prelude::PortFactory;
use std::time::{Duration, Instant};
use swarm_runtime::ipc::{
    self, CommandService, CommandSubscriber, EventListener, EventNotifier, EventService, IpcError,
    IpcNode, MeasurementPublisher, MeasurementService, RunServices,
};

/// The services, kept alive for the run, and physics's ports on them.
pub struct PhysicsPorts {
    measurement_services: Vec<MeasurementService>,
    command_services: Vec<CommandService>,
    wake_services: Vec<EventService>,
    ready_service: EventService,
    /// One each per agent process: its agents' measurements and commands as batches, in
    /// scenario order.
    pub measurements: Vec<MeasurementPublisher>,
    pub commands: Vec<CommandSubscriber>,
    pub wake: Vec<EventNotifier>,
    pub commands_ready: EventListener,
    // Dropped last: the ports and services above belong to it.
    _node: IpcNode,
}

/// Agents whose ports were not connected in time, with what was missing.
#[derive(Debug, thiserror::Error)]
#[error("not connected within {timeout:?}: {}", describe(missing, notifiers))]
pub struct ConnectTimeout {
    pub timeout: Duration,
    /// `(agent id, what is missing)`.
    pub missing: Vec<(u32, String)>,
    /// `(connected, expected)` commands-ready notifiers, one per agent process.
    pub notifiers: (usize, usize),
}

fn describe(missing: &[(u32, String)], notifiers: &(usize, usize)) -> String {
    let mut parts: Vec<String> = missing
        .iter()
        .map(|(id, what)| format!("agent {id} (no {what})"))
        .collect();
    if notifiers.0 < notifiers.1 {
        parts.push(format!(
            "{} of {} agent processes have a commands-ready notifier",
            notifiers.0, notifiers.1
        ));
    }
    parts.join(", ")
}

impl PhysicsPorts {
    /// Creates the run's services and physics's ports; `processes` gives the agent indices of each
    /// agent process.
    pub fn create(
        services: &RunServices,
        processes: &[std::ops::Range<usize>],
    ) -> Result<PhysicsPorts, IpcError> {
        let node = services.create_node("physics")?;
        let mut measurement_services = Vec::with_capacity(processes.len());
        let mut command_services = Vec::with_capacity(processes.len());
        let mut measurements = Vec::with_capacity(processes.len());
        let mut commands = Vec::with_capacity(processes.len());
        let mut wake_services = Vec::with_capacity(processes.len());
        let mut wake = Vec::with_capacity(processes.len());
        for (h, agents) in processes.iter().enumerate() {
            let m = services.measurements(&node, h, true)?;
            measurements.push(ipc::batch_publisher(
                &m,
                "measurement publisher",
                h,
                agents.len(),
            )?);
            measurement_services.push(m);
            let c = services.commands(&node, h, true)?;
            commands.push(c.subscriber_builder().create().map_err(IpcError::port(
                "command subscriber",
                format!("agent process {h}"),
            ))?);
            command_services.push(c);
            let w = services.wake(&node, h, true)?;
            wake.push(w.notifier_builder().create().map_err(IpcError::port(
                "wake notifier",
                format!("agent process {h}"),
            ))?);
            wake_services.push(w);
        }
        let ready_service = services.commands_ready(&node, true)?;
        let commands_ready = ready_service
            .listener_builder()
            .create()
            .map_err(IpcError::port("commands-ready listener", "physics"))?;
        Ok(PhysicsPorts {
            measurement_services,
            command_services,
            wake_services,
            ready_service,
            measurements,
            commands,
            wake,
            commands_ready,
            _node: node,
        })
    }

    /// What agent process `process` still lacks, if anything.
    fn missing(&self, process: usize) -> Option<String> {
        let mut lacks = Vec::new();
        if self.measurement_services[process]
            .dynamic_config()
            .number_of_subscribers()
            < 1
        {
            lacks.push("measurement subscriber");
        }
        if self.command_services[process]
            .dynamic_config()
            .number_of_publishers()
            < 1
        {
            lacks.push("command publisher");
        }
        if self.wake_services[process]
            .dynamic_config()
            .number_of_listeners()
            < 1
        {
            lacks.push("wake listener");
        }
        (!lacks.is_empty()).then(|| lacks.join(", "))
    }

    /// Waits until every agent process's ports are connected: with history 0, a batch
    /// published before its subscriber exists would be lost. `process_of[a]` is agent `a`'s
    /// process; what a process lacks is reported for each of its agents.
    pub fn wait_for_agents(
        &self,
        ids: &[u32],
        process_of: &[usize],
        timeout: Duration,
        stop: impl Fn() -> bool,
    ) -> Result<(), ConnectTimeout> {
        let start = Instant::now();
        loop {
            let lacking: Vec<Option<String>> =
                (0..self.wake.len()).map(|h| self.missing(h)).collect();
            let missing: Vec<(u32, String)> = (0..ids.len())
                .filter_map(|a| lacking[process_of[a]].clone().map(|m| (ids[a], m)))
                .collect();
            let notifiers = self.ready_service.dynamic_config().number_of_notifiers();
            if missing.is_empty() && notifiers >= self.wake.len() {
                return Ok(());
            }
            if start.elapsed() >= timeout || stop() {
                return Err(ConnectTimeout {
                    timeout,
                    missing,
                    notifiers: (notifiers, self.wake.len()),
                });
            }
            std::thread::sleep(Duration::from_millis(2));
        }
    }
}
