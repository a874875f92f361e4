//! The remote host's side: claim one agent process of a run from its router, build that
//! process's controllers from the scenario the run sends, and answer every measurement batch
//! with a command batch, exactly as a local agent process does (`agent::server`), until the run
//! says it is finished or this process is asked to stop. A lost link is waited out: the Zenoh
//! client reconnects, and the run's supervisor decides what the silence meant.

use crate::link::{
    self, claim_key, Assignment, ClaimReply, ClaimRequest, LinkError, LinkSecurity, Role, RunKeys,
};
use crate::seal::{ClaimKey, SEAL_BYTES};
use crate::wire::{self, WIRE_VERSION};
use agent::factory::{BuildError, NullControllers, PaperControllers};
use agent::server::ProcessControllers;
use serde::{Deserialize, Serialize};
use std::time::{Duration, Instant};
use swarm_model::messages::{Command, Measurement, MESSAGE_FORMAT_VERSION};
use swarm_model::{Scenario, ScenarioError};
use swarm_runtime::ipc::process_agents;
use zenoh::qos::{CongestionControl, Priority};
use zenoh::Wait;

/// Why a remote `agents` command could not serve.
#[derive(Debug, thiserror::Error)]
pub enum RemoteError {
    #[error(transparent)]
    Link(#[from] LinkError),
    #[error("the run's scenario does not load here")]
    Scenario(#[from] ScenarioError),
    #[error("the run's controllers cannot be built here")]
    Controller(#[from] BuildError),
    #[error("the run speaks message format {run_messages} and link format {run_wire}; this build speaks {MESSAGE_FORMAT_VERSION} and {WIRE_VERSION}: run the same build on both hosts")]
    Version { run_messages: u32, run_wire: u8 },
    #[error(
        "the run assigned agent process {process} with {agents:?}, which its scenario does not have"
    )]
    BadAssignment { process: usize, agents: Vec<u32> },
    #[error("the run's answer to claim {claim} carries no valid claim key")]
    BadClaimKey { claim: u32 },
    #[error("no measurements from run {run_id} for {idle:?}: the run is gone without saying so, or the link has been down that long")]
    Idle { run_id: String, idle: Duration },
}

/// What a remote serve did, printed when it ends.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct RemoteSummary {
    pub run_id: String,
    pub process: usize,
    pub agents: Vec<u32>,
    /// Measurement batches answered, and those overtaken by a newer one before they were read.
    pub batches: u64,
    pub skipped: u64,
    pub wire_errors: u64,
    pub put_errors: u64,
    /// Whether the run said it was finished (false: stopped by a signal).
    pub run_finished: bool,
}

/// How a remote serves.
pub struct RemoteOptions<'a> {
    pub endpoint: &'a str,
    /// This host's credentials (TLS), or none on an insecure loopback link.
    pub security: &'a LinkSecurity,
    /// A particular agent process, or any the run has not given out.
    pub process: Option<usize>,
    pub name: String,
    /// How long to keep asking for an assignment.
    pub claim_timeout: Duration,
    /// Give up serving after this long without a measurement.
    pub idle_timeout: Duration,
    /// Called once the controllers are built and the link is declared, before serving (the
    /// command applies its real-time settings there).
    pub on_ready: &'a mut dyn FnMut(&Assignment),
    pub stop: &'a dyn Fn() -> bool,
}

fn claim(session: &zenoh::Session, opts: &RemoteOptions) -> Result<Assignment, RemoteError> {
    let request = serde_json::to_vec(&ClaimRequest {
        name: opts.name.clone(),
    })
    .expect("a claim serializes");
    let key = claim_key(opts.process);
    let started = Instant::now();
    let mut last = "no reply".to_string();
    loop {
        if started.elapsed() >= opts.claim_timeout || (opts.stop)() {
            return Err(LinkError::NoAssignment {
                endpoint: opts.endpoint.to_string(),
                waited: opts.claim_timeout,
                last,
            }
            .into());
        }
        let replies = session
            .get(&key)
            .payload(request.clone())
            .timeout(Duration::from_millis(500))
            .wait()
            .map_err(|source| LinkError::Declare {
                what: "assignment query".to_string(),
                source,
            })?;
        while let Ok(reply) = replies.recv() {
            let Ok(sample) = reply.result() else { continue };
            match serde_json::from_slice::<ClaimReply>(&sample.payload().to_bytes()) {
                Ok(ClaimReply::Assigned(a)) => return Ok(a),
                Ok(ClaimReply::Refused(why)) => last = why,
                Err(e) => last = format!("an answer that is no assignment: {e}"),
            }
        }
        std::thread::sleep(Duration::from_millis(100));
    }
}

/// The controllers of the agents the run assigned this process, checked against the run's
/// scenario.
fn assigned_controllers(a: &Assignment) -> Result<(Vec<u32>, ProcessControllers), RemoteError> {
    let scenario = Scenario::from_toml(&a.scenario_toml, &format!("run {}", a.run_id))?;
    let indices = process_agents(scenario.agents.len(), a.agents_per_process, a.process);
    let ids: Vec<u32> = indices.clone().map(|i| scenario.agents[i].id).collect();
    if ids != a.agents || ids.is_empty() {
        return Err(RemoteError::BadAssignment {
            process: a.process,
            agents: a.agents.clone(),
        });
    }
    let controllers = ProcessControllers::build(
        &scenario,
        indices,
        if a.null_controller {
            &NullControllers
        } else {
            &PaperControllers
        },
    )?;
    Ok((ids, controllers))
}

/// Claims an agent process and serves it until the run is finished or `stop` says so.
pub fn serve(opts: RemoteOptions) -> Result<RemoteSummary, RemoteError> {
    let session = link::open(
        Role::Client,
        opts.endpoint,
        opts.claim_timeout,
        opts.security,
    )?;
    let a = claim(&session, &opts)?;
    if a.message_format_version != MESSAGE_FORMAT_VERSION || a.wire_version != WIRE_VERSION {
        return Err(RemoteError::Version {
            run_messages: a.message_format_version,
            run_wire: a.wire_version,
        });
    }
    let seal = ClaimKey::from_hex(a.claim, &a.claim_key)
        .ok_or(RemoteError::BadClaimKey { claim: a.claim })?;
    let (ids, mut controllers) = assigned_controllers(&a)?;
    let keys = RunKeys::new(&a.run_id);
    let declare = |what: &str| {
        let what = format!("{what} of agent process {}", a.process);
        move |source| LinkError::Declare { what, source }
    };
    let measurements = session
        .declare_subscriber(keys.measurements(a.process))
        .wait()
        .map_err(declare("measurement subscriber"))?;
    let finished = session
        .declare_subscriber(keys.finished())
        .wait()
        .map_err(declare("end-of-run subscriber"))?;
    let publisher = session
        .declare_publisher(keys.commands(a.process))
        .congestion_control(CongestionControl::Drop)
        .priority(Priority::RealTime)
        .express(true)
        .wait()
        .map_err(declare("command publisher"))?;
    // Declared last: the gateway opens physics's ports when it sees this, so everything above
    // must already be there.
    let _token = session
        .liveliness()
        .declare_token(keys.remote_alive(a.process))
        .wait()
        .map_err(declare("liveliness token"))?;
    (opts.on_ready)(&a);

    let mut summary = RemoteSummary {
        run_id: a.run_id.clone(),
        process: a.process,
        agents: ids,
        ..RemoteSummary::default()
    };
    let n = controllers.len();
    let mut batch = vec![Measurement::default(); n];
    let mut answers = vec![Command::default(); n];
    let mut bytes = Vec::with_capacity(wire::max_batch_bytes(n) + SEAL_BYTES);
    let mut last_batch = Instant::now();
    while !(opts.stop)() {
        if last_batch.elapsed() >= opts.idle_timeout {
            return Err(RemoteError::Idle {
                run_id: a.run_id.clone(),
                idle: opts.idle_timeout,
            });
        }
        if finished.try_recv().ok().flatten().is_some() {
            summary.run_finished = true;
            break;
        }
        let Ok(Some(mut sample)) = measurements.recv_timeout(Duration::from_millis(100)) else {
            continue;
        };
        last_batch = Instant::now();
        // Compute on the newest state: batches that queued behind it are skipped.
        while let Ok(Some(newer)) = measurements.try_recv() {
            summary.skipped += 1;
            sample = newer;
        }
        let payload = sample.payload().to_bytes();
        if wire::decode_measurements(&payload, a.process as u32, batch.iter_mut()).is_err() {
            summary.wire_errors += 1;
            continue;
        }
        controllers.answer(&batch, answers.iter_mut());
        wire::encode_commands(&mut bytes, a.process as u32, answers.iter());
        seal.seal(&mut bytes);
        if publisher.put(bytes.as_slice()).wait().is_err() {
            summary.put_errors += 1;
            continue;
        }
        summary.batches += 1;
    }
    Ok(summary)
}
