//! What the remote link did in a run (`report.json` `runtime.remote`).

use bridge::gateway::LinkStatus;
use bridge::proxy::ProxyCounts;
use bridge::router::RemoteSlot;

use serde::{Deserialize, Serialize};

/// What the run reports of its link.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RemoteReport {
    pub link: String,
    /// Where the remote hosts connected (the relay's address when there was one).
    pub remote_connect: String,
    pub agents: Vec<u32>,
    pub processes: Vec<RemoteProcessReport>,
    pub relay: Option<RelayReport>,
    /// Payload bytes per second over the link, both ways, over the run's wall time (the relay's
    /// count, Zenoh's framing and keep-alives included, when there was one).
    pub link_bytes_per_s: f64,
    pub security: LinkSecurityReport,
}

/// How the link was protected, and what it refused.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct LinkSecurityReport {
    /// TLS with mutual authentication and per-party access control (false: plain TCP on
    /// loopback, `--insecure-link`).
    pub tls: bool,
    /// SHA-256 of the run's certificate authority, as every party's credentials carry it.
    pub ca_fingerprint: Option<String>,
    /// The file each remote host was to be handed, per remote agent process.
    pub remote_credentials: Vec<std::path::PathBuf>,
    /// Command batches the gateways refused: sealed by no claim of this run (forged), or by a
    /// claim a newer one replaced (superseded). Either is a fault of the run.
    pub forged_batches: u64,
    pub superseded_batches: u64,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RemoteProcessReport {
    #[serde(flatten)]
    pub slot: RemoteSlot,
    /// The gateway's own account, with the remote clock's estimated offset.
    pub gateway: Option<LinkStatus>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RelayReport {
    pub shape: String,
    pub counts: ProxyCounts,
}
