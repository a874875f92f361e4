//! The gateway: on the physics host, stands in for one remote agent process. Towards physics it
//! is that agent process (the same iceoryx2 services, ports and wake-ups), so physics, its
//! deadlines, misses, holds and safe stops, and the supervisor's restarts are those of every
//! local agent; towards the remote host it forwards each measurement batch over Zenoh and
//! each command batch back.
//!
//! Two threads, each with its own iceoryx2 node: `out` waits for physics's wake-up and puts the
//! batch on the link; `in` takes command batches off the link, places the remote's stamps on
//! physics's clock, publishes them and notifies physics. Zenoh's own threads stay at normal
//! priority, whatever the run asks of this process.

use crate::clock::{ClockEstimate, ClockOffset};
use crate::link::{self, LinkError, LinkSecurity, Role, RunKeys};
use crate::seal::{ClaimSecret, SealCheck, SealError};
use crate::wire;
use agent::server::ServeCounts;
use iceoryx2::prelude::EventId;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicI64, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};
use swarm_model::messages::{Command, WARM_UP_TICK};
use swarm_runtime::clock::now_ns;
use swarm_runtime::files::{read_json, write_json_line, FileError};
use swarm_runtime::ipc::{self, open_with_retry, IpcError, MeasurementSubscriber, RunServices};
use zenoh::qos::{CongestionControl, Priority};
use zenoh::sample::SampleKind;
use zenoh::Wait;

/// How often the status file is rewritten while the gateway runs.
const STATUS_EVERY: Duration = Duration::from_millis(500);

/// Why a gateway could not start.
#[derive(Debug, thiserror::Error)]
pub enum GatewayError {
    #[error(transparent)]
    Link(#[from] LinkError),
    #[error(transparent)]
    Ipc(#[from] IpcError),
    #[error("no remote host served agent process {process} within {waited:?} (start `orchestrator agents --connect <the run's link endpoint>` there)")]
    NoRemote { process: usize, waited: Duration },
    #[error("the gateway's {thread} thread could not start")]
    Thread {
        thread: &'static str,
        #[source]
        source: std::io::Error,
    },
    #[error(transparent)]
    File(#[from] FileError),
}

/// The link's side of one gateway: `gateway-<h>.json`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct LinkStatus {
    pub process: usize,
    pub agents: Vec<u32>,
    pub endpoint: String,
    /// Whether the remote's liveliness token is up now.
    pub connected: bool,
    /// Times the remote's token appeared, and vanished (a lost link or a remote that ended).
    pub connects: u64,
    pub disconnects: u64,
    /// Measurement batches put on the link, and their bytes (payload, without Zenoh's framing).
    pub batches_out: u64,
    pub bytes_out: u64,
    /// Command batches taken off the link and published to physics, and their bytes.
    pub batches_in: u64,
    pub bytes_in: u64,
    /// Commands in those batches (warm-up answers not counted).
    pub commands_in: u64,
    /// Measurements overtaken by a newer batch before the gateway forwarded them.
    pub skipped_measurements: u64,
    /// Batches from the link that were not ours or not whole (`wire::WireError`).
    pub wire_errors: u64,
    /// Command batches refused because no claim of this run sealed them (a stranger's, or
    /// altered on the way), and those of a claim a newer claim has replaced (`seal`).
    pub forged_batches: u64,
    pub superseded_batches: u64,
    /// Failed puts, loans, sends or notifications.
    pub ipc_errors: u64,
    /// The remote's clock against physics's (absent before the first round trip).
    pub clock: Option<ClockEstimate>,
    pub finished: bool,
}

impl LinkStatus {
    pub fn path(dir: &Path, process: usize) -> PathBuf {
        dir.join(format!("gateway-{process}.json"))
    }

    pub fn read(path: &Path) -> Result<LinkStatus, FileError> {
        read_json(path, "gateway status")
    }

    /// The counts of the agent process the gateway stands for, as `process-<p>.json` keeps them.
    pub fn serve_counts(&self) -> ServeCounts {
        ServeCounts {
            wakeups: self.batches_out,
            commands: self.commands_in,
            skipped_measurements: self.skipped_measurements,
            ipc_errors: self.ipc_errors + self.wire_errors,
            // Not counted: the gateway forwards whatever is newest after each wait.
            lost_wakeups: 0,
        }
    }
}

/// Counters both threads write.
#[derive(Default)]
struct Shared {
    /// The tick and time (physics's clock) of the last batch put on the link, for the round trip.
    out_tick: AtomicU64,
    out_ns: AtomicU64,
    batches_out: AtomicU64,
    bytes_out: AtomicU64,
    batches_in: AtomicU64,
    bytes_in: AtomicU64,
    commands_in: AtomicU64,
    wire_errors: AtomicU64,
    forged: AtomicU64,
    superseded: AtomicU64,
    ipc_errors: AtomicU64,
    skipped: AtomicU64,
    /// The clock estimate, published by the inbound thread (no lock on the loop's path).
    clock_offset_ns: AtomicI64,
    clock_uncertainty_ns: AtomicU64,
    clock_samples: AtomicU64,
    stop: AtomicBool,
}

/// What the gateway serves.
pub struct GatewayPlan<'a> {
    pub services: &'a RunServices,
    pub run_id: &'a str,
    pub process: usize,
    pub agents: Vec<u32>,
    pub endpoint: &'a str,
    pub security: &'a LinkSecurity,
    /// The run's claim secret: the gateway takes command batches sealed by its newest claim.
    pub secret: ClaimSecret,
    pub connect_timeout: Duration,
    /// How long to wait for a wake-up before looking for a measurement anyway
    /// (`agent::server::wake_timeout`: a wake-up can be lost).
    pub wake_timeout: Duration,
    pub status_dir: &'a Path,
    /// Called once the remote is there and every port is up, before forwarding starts (the
    /// process applies its real-time settings and writes its status there).
    pub on_connected: &'a mut dyn FnMut(),
    pub stop: &'a dyn Fn() -> bool,
}

/// Runs a gateway until `stop` says so. Returns its final status.
pub fn run(plan: GatewayPlan) -> Result<LinkStatus, GatewayError> {
    let h = plan.process;
    let keys = RunKeys::new(plan.run_id);
    let session = link::open(
        Role::Client,
        plan.endpoint,
        plan.connect_timeout,
        plan.security,
    )?;
    let alive = session
        .liveliness()
        .declare_subscriber(keys.remote_alive(h))
        .history(true)
        .wait()
        .map_err(|source| LinkError::Declare {
            what: format!("liveliness subscriber of agent process {h}"),
            source,
        })?;
    let mut status = LinkStatus {
        process: h,
        agents: plan.agents.clone(),
        endpoint: plan.endpoint.to_string(),
        ..LinkStatus::default()
    };
    // Physics waits for this process's ports before its first tick: open them only once the
    // remote serves, so that the run starts with every agent there.
    let waited = Instant::now();
    while !status.connected {
        if waited.elapsed() >= plan.connect_timeout || (plan.stop)() {
            return Err(GatewayError::NoRemote {
                process: h,
                waited: plan.connect_timeout,
            });
        }
        if let Ok(Some(sample)) = alive.recv_timeout(Duration::from_millis(50)) {
            track(&mut status, sample.kind());
        }
    }

    let node = plan.services.create_node(&format!("gateway-{h}-out"))?;
    let timeout = plan.connect_timeout;
    let m = open_with_retry(timeout, || plan.services.measurements(&node, h, false))?;
    let measurements = m.subscriber_builder().create().map_err(IpcError::port(
        "measurement subscriber",
        format!("gateway {h}"),
    ))?;
    let wake_service = open_with_retry(timeout, || plan.services.wake(&node, h, false))?;
    let wake = wake_service
        .listener_builder()
        .create()
        .map_err(IpcError::port("wake listener", format!("gateway {h}")))?;
    let publisher = session
        .declare_publisher(keys.measurements(h))
        .congestion_control(CongestionControl::Drop)
        .priority(Priority::RealTime)
        .express(true)
        .wait()
        .map_err(|source| LinkError::Declare {
            what: format!("measurement publisher of agent process {h}"),
            source,
        })?;

    let shared = Arc::new(Shared::default());
    let inbound = spawn_inbound(&plan, &session, &keys, &shared)?;
    (plan.on_connected)();

    let mut bytes = Vec::with_capacity(wire::max_batch_bytes(plan.agents.len()));
    let mut last_status = Instant::now();
    let status_path = LinkStatus::path(plan.status_dir, h);
    while !(plan.stop)() && !shared.stop.load(Ordering::Relaxed) {
        match ipc::wait_for_notifications(&wake, plan.wake_timeout, |_| {}) {
            Ok(_) => {}
            Err(_) if (plan.stop)() => break,
            Err(_) => {
                shared.ipc_errors.fetch_add(1, Ordering::Relaxed);
            }
        }
        forward_newest(
            &measurements,
            &publisher,
            &mut bytes,
            (h, plan.agents.len()),
            &shared,
        );
        while let Ok(Some(sample)) = alive.try_recv() {
            track(&mut status, sample.kind());
        }
        if last_status.elapsed() >= STATUS_EVERY {
            last_status = Instant::now();
            fill(&mut status, &shared);
            let _ = write_json_line(&status_path, "gateway status", &status);
        }
    }
    shared.stop.store(true, Ordering::Relaxed);
    let _ = inbound.join();
    while let Ok(Some(sample)) = alive.try_recv() {
        track(&mut status, sample.kind());
    }
    fill(&mut status, &shared);
    status.finished = true;
    write_json_line(&status_path, "gateway status", &status)?;
    Ok(status)
}

/// Starts the thread that takes the remote's commands to physics, and waits until its ports are
/// up (or failed).
fn spawn_inbound(
    plan: &GatewayPlan,
    session: &zenoh::Session,
    keys: &RunKeys,
    shared: &Arc<Shared>,
) -> Result<std::thread::JoinHandle<()>, GatewayError> {
    let h = plan.process;
    let timeout = plan.connect_timeout;
    let (ready_tx, ready_rx) = std::sync::mpsc::channel();
    let inbound = {
        let shared = Arc::clone(shared);
        let side = Inbound {
            services: plan.services.clone(),
            session: session.clone(),
            key: keys.commands(h),
            h,
            agents: plan.agents.len(),
            timeout,
            seal: SealCheck::new(plan.secret.clone(), h as u32),
        };
        std::thread::Builder::new()
            .name(format!("gateway-{h}-in"))
            .spawn(move || inbound(side, &shared, ready_tx))
            .map_err(|source| GatewayError::Thread {
                thread: "inbound",
                source,
            })?
    };
    // The inbound side's ports are up (or failed) before physics may start.
    if let Ok(Err(e)) = ready_rx.recv() {
        shared.stop.store(true, Ordering::Relaxed);
        let _ = inbound.join();
        return Err(e);
    }
    Ok(inbound)
}

/// A change of the remote's liveliness token: it connected or left.
fn track(status: &mut LinkStatus, kind: SampleKind) {
    match kind {
        SampleKind::Put => {
            status.connected = true;
            status.connects += 1;
        }
        SampleKind::Delete => {
            status.connected = false;
            status.disconnects += 1;
        }
    }
}

/// Sends the newest measurement batch of agent process `h` (of `agents` agents) over the link;
/// older ones still queued are counted as skipped.
fn forward_newest(
    measurements: &MeasurementSubscriber,
    publisher: &zenoh::pubsub::Publisher<'_>,
    bytes: &mut Vec<u8>,
    (h, agents): (usize, usize),
    shared: &Shared,
) {
    let mut newest = None;
    while let Ok(Some(batch)) = measurements.receive() {
        if newest.is_some() {
            shared.skipped.fetch_add(agents as u64, Ordering::Relaxed);
        }
        newest = Some(batch);
    }
    let Some(batch) = newest else { return };
    let payload = batch.payload();
    wire::encode_measurements(bytes, h as u32, payload.iter().map(|m| &m.0));
    let tick = payload.first().map_or(WARM_UP_TICK, |m| m.tick);
    drop(batch);
    shared.out_ns.store(now_ns(), Ordering::Relaxed);
    shared.out_tick.store(tick, Ordering::Release);
    if publisher.put(bytes.as_slice()).wait().is_ok() {
        shared.batches_out.fetch_add(1, Ordering::Relaxed);
        shared
            .bytes_out
            .fetch_add(bytes.len() as u64, Ordering::Relaxed);
    } else {
        shared.ipc_errors.fetch_add(1, Ordering::Relaxed);
    }
}

fn fill(status: &mut LinkStatus, shared: &Shared) {
    status.batches_out = shared.batches_out.load(Ordering::Relaxed);
    status.bytes_out = shared.bytes_out.load(Ordering::Relaxed);
    status.batches_in = shared.batches_in.load(Ordering::Relaxed);
    status.bytes_in = shared.bytes_in.load(Ordering::Relaxed);
    status.wire_errors = shared.wire_errors.load(Ordering::Relaxed);
    status.forged_batches = shared.forged.load(Ordering::Relaxed);
    status.superseded_batches = shared.superseded.load(Ordering::Relaxed);
    status.ipc_errors = shared.ipc_errors.load(Ordering::Relaxed);
    status.commands_in = shared.commands_in.load(Ordering::Relaxed);
    status.skipped_measurements = shared.skipped.load(Ordering::Relaxed);
    status.clock = match shared.clock_samples.load(Ordering::Acquire) {
        0 => None,
        samples => Some(ClockEstimate {
            offset_ns: shared.clock_offset_ns.load(Ordering::Relaxed),
            uncertainty_ns: shared.clock_uncertainty_ns.load(Ordering::Relaxed),
            samples,
        }),
    };
}

/// A command answering the batch sent last times the round trip: one more sample of the remote
/// clock's offset.
fn observe_clock(clock: &mut ClockOffset, first: &Command, arrived: u64, shared: &Shared) {
    let out_tick = shared.out_tick.load(Ordering::Acquire);
    if first.tick == out_tick && first.tick != WARM_UP_TICK {
        let out_ns = shared.out_ns.load(Ordering::Relaxed);
        clock.observe(out_ns, first.woke_ns, first.sent_ns, arrived);
        if let Some(e) = clock.estimate() {
            shared.clock_offset_ns.store(e.offset_ns, Ordering::Relaxed);
            shared
                .clock_uncertainty_ns
                .store(e.uncertainty_ns, Ordering::Relaxed);
            shared.clock_samples.store(e.samples, Ordering::Release);
        }
    }
}

/// What the inbound thread owns.
struct Inbound {
    services: RunServices,
    session: zenoh::Session,
    key: String,
    h: usize,
    agents: usize,
    timeout: Duration,
    seal: SealCheck,
}

/// Counts a batch whose seal does not open.
fn refused(e: SealError, shared: &Shared) {
    match e {
        SealError::Superseded { .. } => shared.superseded.fetch_add(1, Ordering::Relaxed),
        SealError::Forged { .. } | SealError::Unsealed { .. } => {
            shared.forged.fetch_add(1, Ordering::Relaxed)
        }
    };
}

/// The inbound thread: command batches from the link to physics.
fn inbound(
    mut side: Inbound,
    shared: &Shared,
    ready: std::sync::mpsc::Sender<Result<(), GatewayError>>,
) {
    let (h, agents, timeout) = (side.h, side.agents, side.timeout);
    let (services, session, key) = (&side.services, &side.session, side.key.as_str());
    let ports = (|| -> Result<_, GatewayError> {
        let node = services.create_node(&format!("gateway-{h}-in"))?;
        let c = open_with_retry(timeout, || services.commands(&node, h, false))?;
        let publisher = ipc::batch_publisher(&c, "command publisher", h, agents)?;
        let ready_service = open_with_retry(timeout, || services.commands_ready(&node, false))?;
        let notifier = ready_service
            .notifier_builder()
            .create()
            .map_err(IpcError::port(
                "commands-ready notifier",
                format!("gateway {h}"),
            ))?;
        let subscriber =
            session
                .declare_subscriber(key)
                .wait()
                .map_err(|source| LinkError::Declare {
                    what: format!("command subscriber of agent process {h}"),
                    source,
                })?;
        Ok((node, c, publisher, ready_service, notifier, subscriber))
    })();
    let (_node, _c, publisher, _ready_service, notifier, subscriber) = match ports {
        Ok(p) => {
            let _ = ready.send(Ok(()));
            p
        }
        Err(e) => {
            let _ = ready.send(Err(e));
            return;
        }
    };
    let mut clock = ClockOffset::default();
    while !shared.stop.load(Ordering::Relaxed) {
        let Ok(Some(sample)) = subscriber.recv_timeout(Duration::from_millis(100)) else {
            continue;
        };
        let arrived = now_ns();
        let sealed = sample.payload().to_bytes();
        let bytes = match side.seal.open(&sealed) {
            Ok(body) => body,
            Err(e) => {
                refused(e, shared);
                continue;
            }
        };
        let Ok(mut loan) = publisher.loan_slice(agents) else {
            shared.ipc_errors.fetch_add(1, Ordering::Relaxed);
            continue;
        };
        let decoded = wire::decode_commands(
            bytes,
            h as u32,
            loan.payload_mut().iter_mut().map(|c| &mut c.0),
        );
        if decoded.is_err() {
            shared.wire_errors.fetch_add(1, Ordering::Relaxed);
            continue;
        }
        observe_clock(&mut clock, &loan.payload()[0].0, arrived, shared);
        for c in loan.payload_mut() {
            if c.tick != WARM_UP_TICK {
                c.woke_ns = clock.to_local(c.woke_ns);
                c.sent_ns = clock.to_local(c.sent_ns);
            }
        }
        let commands = loan
            .payload()
            .iter()
            .filter(|c| c.tick != WARM_UP_TICK)
            .count();
        if loan.send().is_err()
            || notifier
                .notify_with_custom_event_id(EventId::new(h))
                .is_err()
        {
            shared.ipc_errors.fetch_add(1, Ordering::Relaxed);
            continue;
        }
        shared.batches_in.fetch_add(1, Ordering::Relaxed);
        shared
            .bytes_in
            .fetch_add(sealed.len() as u64, Ordering::Relaxed);
        shared
            .commands_in
            .fetch_add(commands as u64, Ordering::Relaxed);
    }
}
