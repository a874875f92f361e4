//! The run's iceoryx2 services, named and sized in one place so that physics (which creates
//! them) and the agent processes (which open them) always agree.
//!
//! Per agent process `p`: `<prefix>/process/<p>/measurements` (physics -> process) and
//! `<prefix>/process/<p>/commands` (process -> physics), each a slice with one element per agent
//! the process runs, in scenario order, and exactly one publisher and one subscriber; and the
//! event `<prefix>/process/<p>/wake` that physics notifies once that process's measurements are
//! out. One event `<prefix>/commands-ready` that every agent process notifies after publishing
//! its commands. The per-run prefix keeps two runs on one machine apart.
//!
//! The services are per process, not per agent, because each port costs physics a loan, a send
//! or a receive every tick and each service its shared-memory files at start-up: a batch per
//! process is the same bytes at a fraction of the calls (BENCHMARKS.md, "Over processes at
//! scale").

use crate::payload::{CommandPayload, MeasurementPayload};
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::{event, publish_subscribe};
use std::time::{Duration, Instant};

/// The service variant of every port of the run: iceoryx2's default (Unix datagram socket
/// events), or with the `semaphore-event` feature a semaphore in shared memory.
#[cfg(not(feature = "semaphore-event"))]
pub type Ipc = ipc::Service;
#[cfg(feature = "semaphore-event")]
pub type Ipc = variant::SemaphoreIpc;

pub mod domain;
pub mod variant;
mod wait;

pub use wait::wait_for_notifications;

/// Whether a listener's timed wait polls (the semaphore event's does, yielding and sleeping in
/// turn, because POSIX semaphores wait with a timeout only on the wall clock): a process that
/// waits with no deadline of its own should then block instead.
pub const TIMED_WAIT_POLLS: bool = cfg!(feature = "semaphore-event");
pub type IpcNode = Node<Ipc>;
pub type MeasurementPublisher = Publisher<Ipc, [MeasurementPayload], ()>;
pub type MeasurementSubscriber = Subscriber<Ipc, [MeasurementPayload], ()>;
pub type CommandPublisher = Publisher<Ipc, [CommandPayload], ()>;
pub type CommandSubscriber = Subscriber<Ipc, [CommandPayload], ()>;
pub type MeasurementService = publish_subscribe::PortFactory<Ipc, [MeasurementPayload], ()>;
pub type CommandService = publish_subscribe::PortFactory<Ipc, [CommandPayload], ()>;
pub type EventService = event::PortFactory<Ipc>;
pub type EventNotifier = Notifier<Ipc>;
pub type EventListener = Listener<Ipc>;

/// Command batches an agent process may have in flight towards physics: the current one and a
/// few late ones, which physics discards and counts.
const COMMAND_BUFFER: usize = 4;
/// Measurement batches waiting for an agent process: when it falls behind, the oldest is
/// overwritten, so it always computes on the newest state.
const MEASUREMENT_BUFFER: usize = 2;

/// The iceoryx2 error behind an [`IpcError`], kept whole as its source.
pub type Cause = Box<dyn std::error::Error + Send + Sync + 'static>;

/// Why setting up a run's iceoryx2 services or ports failed. Each variant names what was being
/// done and keeps iceoryx2's own error as its source.
#[derive(Debug, thiserror::Error)]
pub enum IpcError {
    /// The run id cannot be part of a service name.
    #[error(
        "run id {run_id:?} is not usable: a run id is non-empty ASCII letters, digits, '-' and '_'"
    )]
    RunId { run_id: String },
    /// iceoryx2 refused a node or service name.
    #[error("{name:?} is not a valid iceoryx2 {kind} name")]
    Name {
        kind: &'static str,
        name: String,
        #[source]
        source: Cause,
    },
    /// The process's node could not be created.
    #[error("cannot create the iceoryx2 node {name}")]
    Node {
        name: String,
        #[source]
        source: iceoryx2::node::NodeCreationFailure,
    },
    /// A service could not be created (physics) or opened (agents).
    #[error("cannot {} the iceoryx2 service {service}", if *.create { "create" } else { "open" })]
    Service {
        service: String,
        create: bool,
        #[source]
        source: Cause,
    },
    /// A port (publisher, subscriber, notifier, listener) could not be created on a service.
    #[error("cannot create the {port} of {owner}")]
    Port {
        port: &'static str,
        owner: String,
        #[source]
        source: Cause,
    },
    /// The node listing that finds dead nodes failed.
    #[error("cannot list the iceoryx2 nodes of the run")]
    ListNodes {
        #[source]
        source: iceoryx2::node::NodeListFailure,
    },
}

impl IpcError {
    /// A port-creation failure: `port` of `owner` (e.g. "measurement subscriber", "agent 3").
    pub fn port<E: std::error::Error + Send + Sync + 'static>(
        port: &'static str,
        owner: impl Into<String>,
    ) -> impl FnOnce(E) -> IpcError {
        let owner = owner.into();
        move |e| IpcError::Port {
            port,
            owner,
            source: Box::new(e),
        }
    }
}

fn service_error<E: std::error::Error + Send + Sync + 'static>(
    service: &ServiceName,
    create: bool,
) -> impl FnOnce(E) -> IpcError + '_ {
    move |e| IpcError::Service {
        service: service.to_string(),
        create,
        source: Box::new(e),
    }
}

/// Quiet iceoryx2's own logging (it would warn in every process that no config file exists);
/// failures still reach the user through [`IpcError`].
pub fn quiet_logging() {
    set_log_level(LogLevel::Error);
}

/// A fresh run identifier: process id and monotonic time, unique on this host.
pub fn new_run_id() -> String {
    format!("run{}x{:x}", std::process::id(), crate::clock::now_ns())
}

/// The shape of a run that sizes the services: how many agents and agent processes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RunShape {
    pub agents: usize,
    pub processes: usize,
}

/// The names of one run's services.
#[derive(Clone, Debug)]
pub struct RunServices {
    prefix: String,
    shape: RunShape,
    /// The run's own iceoryx2 domain ([`domain`]).
    config: Config,
}

impl RunServices {
    pub fn new(run_id: &str, shape: RunShape) -> Result<RunServices, IpcError> {
        let ok = !run_id.is_empty()
            && run_id
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_');
        if !ok {
            return Err(IpcError::RunId {
                run_id: run_id.to_string(),
            });
        }
        Ok(RunServices {
            prefix: format!("swarm/{run_id}"),
            shape,
            config: domain::config(run_id)?,
        })
    }

    /// A node of this run in the run's domain, named after the process's role.
    pub fn create_node(&self, name: &str) -> Result<Node<Ipc>, IpcError> {
        create_node(name, &self.config)
    }

    pub fn shape(&self) -> RunShape {
        self.shape
    }

    fn name(&self, tail: &str) -> Result<ServiceName, IpcError> {
        let full = format!("{}/{tail}", self.prefix);
        ServiceName::new(&full).map_err(|e| IpcError::Name {
            kind: "service",
            name: full.clone(),
            source: Box::new(e),
        })
    }

    /// A one-to-one publish-subscribe service of slices of `T`: exactly one publisher and one
    /// subscriber, history 0, safe overflow. `create` on the physics side, open otherwise.
    fn one_to_one<T: std::fmt::Debug + ZeroCopySend>(
        &self,
        node: &Node<Ipc>,
        tail: &str,
        buffer: usize,
        borrowed: usize,
        create: bool,
    ) -> Result<publish_subscribe::PortFactory<Ipc, [T], ()>, IpcError> {
        let name = self.name(tail)?;
        let builder = node
            .service_builder(&name)
            .publish_subscribe::<[T]>()
            .max_publishers(1)
            .max_subscribers(1)
            .max_nodes(2)
            .history_size(0)
            .subscriber_max_buffer_size(buffer)
            .subscriber_max_borrowed_samples(borrowed)
            .enable_safe_overflow(true);
        if create {
            builder.create().map_err(service_error(&name, true))
        } else {
            builder.open().map_err(service_error(&name, false))
        }
    }

    /// The measurement batches of agent process `process`. The process holds the newest batch
    /// while it reads past older ones, hence two borrowed samples.
    pub fn measurements(
        &self,
        node: &Node<Ipc>,
        process: usize,
        create: bool,
    ) -> Result<MeasurementService, IpcError> {
        self.one_to_one(
            node,
            &format!("process/{process}/measurements"),
            MEASUREMENT_BUFFER,
            2,
            create,
        )
    }

    /// The command batches of agent process `process`.
    pub fn commands(
        &self,
        node: &Node<Ipc>,
        process: usize,
        create: bool,
    ) -> Result<CommandService, IpcError> {
        self.one_to_one(
            node,
            &format!("process/{process}/commands"),
            COMMAND_BUFFER,
            1,
            create,
        )
    }

    /// The wake-up event of agent process `process`.
    pub fn wake(
        &self,
        node: &Node<Ipc>,
        process: usize,
        create: bool,
    ) -> Result<EventService, IpcError> {
        let name = self.name(&format!("process/{process}/wake"))?;
        let builder = node
            .service_builder(&name)
            .event()
            .max_notifiers(1)
            .max_listeners(1)
            .max_nodes(2);
        if create {
            builder.create().map_err(service_error(&name, true))
        } else {
            builder.open().map_err(service_error(&name, false))
        }
    }

    /// The event every agent process notifies once its commands are out, with its process index
    /// as the event id so that physics reads only that process's command ports.
    pub fn commands_ready(&self, node: &Node<Ipc>, create: bool) -> Result<EventService, IpcError> {
        let name = self.name("commands-ready")?;
        let builder = node
            .service_builder(&name)
            .event()
            .max_notifiers(self.shape.processes)
            .max_listeners(1)
            .event_id_max_value(self.shape.processes)
            .max_nodes(self.shape.processes + 1);
        if create {
            builder.create().map_err(service_error(&name, true))
        } else {
            builder.open().map_err(service_error(&name, false))
        }
    }
}

fn create_node(name: &str, config: &Config) -> Result<Node<Ipc>, IpcError> {
    let node_name = NodeName::new(name).map_err(|e| IpcError::Name {
        kind: "node",
        name: name.to_string(),
        source: Box::new(e),
    })?;
    NodeBuilder::new()
        .name(&node_name)
        .config(config)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<Ipc>()
        .map_err(|source| IpcError::Node {
            name: name.to_string(),
            source,
        })
}

/// The `port` (e.g. "measurement publisher") of agent process `process`'s batches, exactly
/// `agents` long: a static slice length, so a loan never reallocates the data segment on the
/// tick.
pub fn batch_publisher<T: std::fmt::Debug + ZeroCopySend>(
    service: &publish_subscribe::PortFactory<Ipc, [T], ()>,
    port: &'static str,
    process: usize,
    agents: usize,
) -> Result<Publisher<Ipc, [T], ()>, IpcError> {
    service
        .publisher_builder()
        .initial_max_slice_len(agents)
        .allocation_strategy(AllocationStrategy::Static)
        .create()
        .map_err(IpcError::port(port, format!("agent process {process}")))
}

/// The timeout to wait for `remaining_ns` more nanoseconds, or `None` when less than a
/// microsecond remains: not worth a system call, and iceoryx2's own timed waits read a
/// zero timeout as *none*, blocking until a notification comes. Rounded up, so the wait never
/// ends early.
pub fn listener_timeout(remaining_ns: u64) -> Option<Duration> {
    (remaining_ns >= 1_000).then(|| Duration::from_micros(remaining_ns.div_ceil(1_000)))
}

/// Retries `open` until it succeeds or `timeout` passes: agent processes may start before
/// physics has created the services.
pub fn open_with_retry<T>(
    timeout: Duration,
    mut open: impl FnMut() -> Result<T, IpcError>,
) -> Result<T, IpcError> {
    let start = Instant::now();
    loop {
        match open() {
            Ok(v) => return Ok(v),
            Err(e) if start.elapsed() >= timeout => return Err(e),
            Err(_) => std::thread::sleep(Duration::from_millis(5)),
        }
    }
}

/// The agent indices hosted by agent process `host` when each hosts `per_process` agents:
/// contiguous runs in scenario order.
pub fn process_agents(agents: usize, per_process: usize, process: usize) -> std::ops::Range<usize> {
    let start = (process * per_process).min(agents);
    start..(start + per_process).min(agents)
}

/// How many agent processes run `agents` agents at `per_process` each.
pub fn process_count(agents: usize, per_process: usize) -> usize {
    agents.div_ceil(per_process.max(1))
}

/// What [`remove_dead_nodes`] found.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Cleanup {
    /// Dead nodes (of processes that were killed) whose files were removed.
    pub removed: usize,
    /// Dead nodes that could not be removed (another process is removing them, or no
    /// permission).
    pub failed: usize,
    /// Segments a killed process left empty, removed first.
    pub unsized_removed: usize,
    /// Nothing else was done: an empty segment is too young to tell a dead process's from one
    /// being made (iceoryx2 would wait for ever on it); call again a few ms later.
    pub deferred: bool,
}

/// Removes the files of every dead iceoryx2 node of run `run_id`: a killed agent process's, so
/// that its successor can take its ports. Call it once the dead process is reaped.
pub fn remove_dead_nodes(run_id: &str) -> Result<Cleanup, IpcError> {
    let found = domain::remove_unsized_segments(run_id, UNSIZED_MIN_AGE);
    let mut cleanup = Cleanup {
        unsized_removed: found.removed,
        deferred: found.young > 0,
        ..Cleanup::default()
    };
    if cleanup.deferred {
        return Ok(cleanup);
    }
    let config = domain::config(run_id)?;
    Node::<Ipc>::list(&config, |state| {
        if let NodeState::Dead(view) = state {
            match view.try_remove_stale_resources() {
                Ok(()) => cleanup.removed += 1,
                Err(_) => cleanup.failed += 1,
            }
        }
        CallbackProgression::Continue
    })
    .map_err(|source| IpcError::ListNodes { source })?;
    Ok(cleanup)
}

/// How long a shared-memory segment stays empty before it is taken for a killed process's: a
/// live process sizes one microseconds after creating it.
pub const UNSIZED_MIN_AGE: Duration = Duration::from_millis(20);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_listener_timeout_is_never_below_a_microsecond_and_never_shorter_than_asked() {
        assert_eq!(listener_timeout(0), None);
        assert_eq!(listener_timeout(999), None);
        assert_eq!(listener_timeout(1_000), Some(Duration::from_micros(1)));
        assert_eq!(listener_timeout(1_001), Some(Duration::from_micros(2)));
        assert_eq!(
            listener_timeout(499_999_999),
            Some(Duration::from_micros(500_000))
        );
    }

    #[test]
    fn a_wait_collects_what_is_pending_at_once_and_otherwise_times_out() {
        quiet_logging();
        let run_id = format!("timeout{}", std::process::id());
        let _domain = domain::RunDomain::claim(&run_id).unwrap();
        let services = RunServices::new(
            &run_id,
            RunShape {
                agents: 1,
                processes: 1,
            },
        )
        .unwrap();
        let node = services.create_node("timeout-check").unwrap();
        let wake = services.wake(&node, 0, true).unwrap();
        let listener = wake.listener_builder().create().unwrap();
        let notifier = wake.notifier_builder().create().unwrap();
        for remaining_ns in [1_000, 1_500, 20_000] {
            let timeout = listener_timeout(remaining_ns).unwrap();
            assert_eq!(
                wait_for_notifications(&listener, timeout, |_| {}).unwrap(),
                0
            );
        }
        // A notification sent before the wait is collected by it, once.
        notifier.notify().unwrap();
        let mut woken = 0;
        let long = Duration::from_secs(10);
        assert_eq!(
            wait_for_notifications(&listener, long, |_| woken += 1).unwrap(),
            1
        );
        assert_eq!(woken, 1);
        let short = Duration::from_micros(200);
        assert_eq!(wait_for_notifications(&listener, short, |_| {}).unwrap(), 0);
        // One sent while the wait sleeps ends it (from a node of its own, as another process's;
        // the service takes one notifier).
        drop(notifier);
        let sender = std::thread::spawn(move || {
            let shape = RunShape {
                agents: 1,
                processes: 1,
            };
            let services = RunServices::new(&run_id, shape).unwrap();
            let node = services.create_node("timeout-notifier").unwrap();
            let wake = services.wake(&node, 0, false).unwrap();
            let notifier = wake.notifier_builder().create().unwrap();
            std::thread::sleep(Duration::from_millis(20));
            notifier.notify().unwrap();
        });
        assert_eq!(wait_for_notifications(&listener, long, |_| {}).unwrap(), 1);
        sender.join().unwrap();
    }
}
