//! The Zenoh side of a run: how each party's session is configured, the key expressions of a
//! run, and the assignment a remote host asks for.
//!
//! Topology: the orchestrator opens the run's Zenoh **router** on the listen endpoint. Every
//! gateway (one per remote agent process, on the physics host) and every remote `agents`
//! command is a Zenoh **client** of that router, so a remote host needs only the router's
//! address, and each gateway is supervised like the agent process it stands for.

use serde::{Deserialize, Serialize};
use std::time::Duration;
use zenoh::{Config, Session, Wait};

/// What went wrong on the Zenoh link, with Zenoh's own error kept as the source.
#[derive(Debug, thiserror::Error)]
pub enum LinkError {
    #[error("{endpoint:?} is not a Zenoh endpoint (e.g. tcp/127.0.0.1:7447)")]
    Endpoint { endpoint: String },
    #[error("cannot configure the Zenoh session ({key})")]
    Config {
        key: &'static str,
        #[source]
        source: zenoh::Error,
    },
    #[error("cannot open the Zenoh session of the {role} on {endpoint}")]
    Open {
        role: &'static str,
        endpoint: String,
        #[source]
        source: zenoh::Error,
    },
    #[error("cannot declare the {what} on the Zenoh link")]
    Declare {
        what: String,
        #[source]
        source: zenoh::Error,
    },
    #[error("no run on {endpoint} gave this host agents to serve within {waited:?}: {last}")]
    NoAssignment {
        endpoint: String,
        waited: Duration,
        last: String,
    },
}

/// How long a silent link stays up: Zenoh sends a keep-alive every quarter of it and closes the
/// session when a whole lease passes without a byte. 1 s, where Zenoh's default is 10 s, so that
/// a cut link is seen within a second, and a 1 % lossy link still keeps it.
const LEASE_MS: u64 = 1_000;

/// The key of the assignment query every remote `agents` command sends first.
pub const CLAIM_KEY: &str = "swarm/claim";

/// Checks that `endpoint` reads as a Zenoh locator: `<protocol>/<address>`.
pub fn check_endpoint(endpoint: &str) -> Result<(), LinkError> {
    let ok = endpoint
        .split_once('/')
        .is_some_and(|(proto, addr)| !proto.is_empty() && !addr.is_empty());
    if ok {
        Ok(())
    } else {
        Err(LinkError::Endpoint {
            endpoint: endpoint.to_string(),
        })
    }
}

fn set(config: &mut Config, key: &'static str, json5: &str) -> Result<(), LinkError> {
    config
        .insert_json5(key, json5)
        .map_err(|source| LinkError::Config { key, source })
}

/// The role of a session on the link.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Role {
    /// The run's router: listens on the endpoint.
    Router,
    /// A gateway or a remote `agents` command: connects to the router, and reconnects for as
    /// long as it runs.
    Client,
}

/// Opens a session of `role` on `endpoint`; a client waits up to `wait` for the router.
/// Multicast scouting is off: a run's parties find each other only through the endpoint they
/// are given, never another run on the network.
pub fn open(role: Role, endpoint: &str, wait: Duration) -> Result<Session, LinkError> {
    check_endpoint(endpoint)?;
    let mut config = Config::default();
    let quoted = serde_json::to_string(endpoint).expect("a string serializes");
    set(&mut config, "scouting/multicast/enabled", "false")?;
    set(
        &mut config,
        "transport/link/tx/lease",
        &LEASE_MS.to_string(),
    )?;
    match role {
        Role::Router => {
            set(&mut config, "mode", "\"router\"")?;
            set(&mut config, "listen/endpoints", &format!("[{quoted}]"))?;
        }
        Role::Client => {
            set(&mut config, "mode", "\"client\"")?;
            set(&mut config, "connect/endpoints", &format!("[{quoted}]"))?;
            // The router may not be up yet: keep trying for `wait`, then fail. A link cut later
            // is reconnected at the retry period for as long as the session lives.
            let wait_ms = wait.as_millis().max(1).to_string();
            set(&mut config, "connect/timeout_ms", &wait_ms)?;
            set(&mut config, "connect/exit_on_failure", "true")?;
            set(
                &mut config,
                "connect/retry",
                "{period_init_ms: 50, period_max_ms: 250, period_increase_factor: 2}",
            )?;
        }
    }
    zenoh::open(config)
        .wait()
        .map_err(|source| LinkError::Open {
            role: match role {
                Role::Router => "run's router",
                Role::Client => "client",
            },
            endpoint: endpoint.to_string(),
            source,
        })
}

/// The key expressions of one run.
#[derive(Clone, Debug)]
pub struct RunKeys {
    prefix: String,
}

impl RunKeys {
    pub fn new(run_id: &str) -> RunKeys {
        RunKeys {
            prefix: format!("swarm/{run_id}"),
        }
    }

    /// Physics -> remote agent process `process`.
    pub fn measurements(&self, process: usize) -> String {
        format!("{}/process/{process}/measurements", self.prefix)
    }

    /// Remote agent process `process` -> physics.
    pub fn commands(&self, process: usize) -> String {
        format!("{}/process/{process}/commands", self.prefix)
    }

    /// The liveliness token of the remote serving `process`: it vanishes when that process ends or
    /// its link is lost.
    pub fn remote_alive(&self, process: usize) -> String {
        format!("{}/remote/{process}", self.prefix)
    }

    pub fn remote_alive_any(&self) -> String {
        format!("{}/remote/*", self.prefix)
    }

    /// Put once by the orchestrator when the run is over: remote hosts stop serving.
    pub fn finished(&self) -> String {
        format!("{}/finished", self.prefix)
    }
}

/// What a remote `agents` command asks the run for.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct ClaimRequest {
    /// A particular agent process of the run, or any one not yet served.
    pub process: Option<usize>,
    /// Who asks (host name and pid), for the run's report.
    pub name: String,
}

/// What the run gives a remote `agents` command to serve: one agent process's agents.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Assignment {
    pub run_id: String,
    pub process: usize,
    /// Scenario ids of the agents the process runs, in batch order.
    pub agents: Vec<u32>,
    pub agents_per_process: usize,
    /// The validated scenario, as TOML: the remote builds the same controllers from it.
    pub scenario_toml: String,
    pub null_controller: bool,
    pub message_format_version: u32,
    pub wire_version: u8,
}

/// The run's answer to a claim.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub enum ClaimReply {
    Assigned(Assignment),
    Refused(String),
}
