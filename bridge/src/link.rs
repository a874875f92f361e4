//! The Zenoh side of a run: how each party's session is configured, the key expressions of a
//! run, and the assignment a remote host asks for.
//!
//! Topology: the orchestrator opens the run's Zenoh **router** on the listen endpoint. Every
//! gateway (one per remote agent process, on the physics host) and every remote `agents`
//! command is a Zenoh **client** of that router, so a remote host needs only the router's
//! address, and each gateway is supervised like the agent process it stands for.
//!
//! Security: every party speaks TLS with mutual authentication (`tls/` endpoints), each with
//! its own certificate from the run's key set (`credentials`), and the router lets each party
//! touch only its own agent process's keys (`access`). Plain TCP (`tcp/`) is refused unless the
//! run asked for an insecure link, and then only on a loopback address.

use crate::credentials::Credentials;
use serde::{Deserialize, Serialize};
use std::time::Duration;
use zenoh::{Config, Session, Wait};

/// What went wrong on the Zenoh link, with Zenoh's own error kept as the source.
#[derive(Debug, thiserror::Error)]
pub enum LinkError {
    #[error("{endpoint:?} is not a Zenoh endpoint (e.g. tls/127.0.0.1:7447)")]
    Endpoint { endpoint: String },
    #[error("{endpoint:?} would carry the link unencrypted: give a tls/ endpoint (the run makes its keys), or tcp/ on a loopback address with --insecure-link")]
    Unencrypted { endpoint: String },
    #[error("--insecure-link takes a tcp/ endpoint on a loopback address (127.0.0.0/8, [::1], localhost); {endpoint:?} is not one")]
    NotLoopback { endpoint: String },
    #[error("cannot configure the Zenoh session ({key})")]
    Config {
        key: &'static str,
        #[source]
        source: zenoh::Error,
    },
    #[error("cannot open the Zenoh session of the {role} on {endpoint}{hint}")]
    Open {
        role: &'static str,
        endpoint: String,
        hint: &'static str,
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

/// Every claim's key: `swarm/claim/<p>` for agent process `p`, `swarm/claim/any` for any.
pub const CLAIM_KEYS: &str = "swarm/claim/*";

/// The key of the claim a remote `agents` command sends first.
pub fn claim_key(process: Option<usize>) -> String {
    match process {
        Some(p) => format!("swarm/claim/{p}"),
        None => "swarm/claim/any".to_string(),
    }
}

/// How a session proves who it is on the link.
#[derive(Clone, Debug)]
pub enum LinkSecurity {
    /// TLS with mutual authentication under this party's credentials; a router also enforces
    /// the access-control configuration (Zenoh's `access_control` section, as JSON).
    Tls {
        credentials: Box<Credentials>,
        access: Option<serde_json::Value>,
    },
    /// Plain TCP, anyone who reaches the port is in: loopback addresses only.
    Insecure,
}

/// Whether `address` (the part after `tcp/`) is on this machine only.
fn is_loopback(address: &str) -> bool {
    let host = match address.rsplit_once(':') {
        Some((host, _port)) => host.trim_start_matches('[').trim_end_matches(']'),
        None => address,
    };
    host == "localhost"
        || host
            .parse::<std::net::IpAddr>()
            .is_ok_and(|ip| ip.is_loopback())
}

/// Checks that `endpoint` reads as a Zenoh locator (`<protocol>/<address>`) that `security`
/// can use: `tls/` for a secure link, `tcp/` on loopback for an insecure one.
pub fn check_endpoint(endpoint: &str, security: &LinkSecurity) -> Result<(), LinkError> {
    let Some((protocol, address)) = endpoint
        .split_once('/')
        .filter(|(p, a)| !p.is_empty() && !a.is_empty())
    else {
        return Err(LinkError::Endpoint {
            endpoint: endpoint.to_string(),
        });
    };
    match (security, protocol) {
        (LinkSecurity::Tls { .. }, "tls") => Ok(()),
        (LinkSecurity::Insecure, "tcp") if is_loopback(address) => Ok(()),
        (LinkSecurity::Tls { .. }, _) => Err(LinkError::Unencrypted {
            endpoint: endpoint.to_string(),
        }),
        (LinkSecurity::Insecure, _) => Err(LinkError::NotLoopback {
            endpoint: endpoint.to_string(),
        }),
    }
}

fn base64(pem: &str) -> String {
    use base64::Engine;
    let text = base64::engine::general_purpose::STANDARD.encode(pem);
    serde_json::to_string(&text).expect("a string serializes")
}

/// The TLS section of a session's configuration: its own certificate and key, and the run's
/// authority as the one it trusts. Names are not checked (the authority is made for one run and
/// signs no one else); the peer's certificate and its purpose (server, client) are.
fn configure_tls(config: &mut Config, role: Role, c: &Credentials) -> Result<(), LinkError> {
    set(
        config,
        "transport/link/tls/root_ca_certificate_base64",
        &base64(&c.ca_certificate),
    )?;
    let (key, cert) = match role {
        Role::Router => (
            "transport/link/tls/listen_private_key_base64",
            "transport/link/tls/listen_certificate_base64",
        ),
        Role::Client => (
            "transport/link/tls/connect_private_key_base64",
            "transport/link/tls/connect_certificate_base64",
        ),
    };
    set(config, key, &base64(&c.private_key))?;
    set(config, cert, &base64(&c.certificate))?;
    set(config, "transport/link/tls/enable_mtls", "true")?;
    set(config, "transport/link/tls/verify_name_on_connect", "false")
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

/// Opens a session of `role` on `endpoint` with `security`; a client waits up to `wait` for
/// the router. Multicast scouting is off: a run's parties find each other only through the
/// endpoint they are given, never another run on the network.
pub fn open(
    role: Role,
    endpoint: &str,
    wait: Duration,
    security: &LinkSecurity,
) -> Result<Session, LinkError> {
    check_endpoint(endpoint, security)?;
    let mut config = Config::default();
    if let LinkSecurity::Tls {
        credentials,
        access,
    } = security
    {
        configure_tls(&mut config, role, credentials)?;
        if let (Role::Router, Some(access)) = (role, access) {
            set(&mut config, "access_control", &access.to_string())?;
        }
    }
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
            hint: match security {
                LinkSecurity::Tls { .. } => " (on a TLS link both sides need keys of one run's authority: compare the authority fingerprints `run` and `agents` print)",
                LinkSecurity::Insecure => "",
            },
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

/// What a remote `agents` command sends with its claim (the agent process it claims is in the
/// claim's key).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct ClaimRequest {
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
    /// The claim's number on this agent process (from 1) and its key (hex), which seals every
    /// command batch (`seal`): the gateway takes commands only from the newest claim's holder.
    pub claim: u32,
    pub claim_key: String,
}

/// The run's answer to a claim.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub enum ClaimReply {
    Assigned(Assignment),
    Refused(String),
}
