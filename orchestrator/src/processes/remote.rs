//! A run with agents on other hosts: which agent processes are remote, the run's Zenoh router,
//! the remote `agents` commands started here for loopback tests and benchmarks (optionally
//! behind a delaying, lossy relay), and what the run reports of its link.

pub use crate::contract::remote::{RelayReport, RemoteProcessReport, RemoteReport};

use crate::contract::remote::LinkSecurityReport;
use bridge::credentials::{Credentials, CredentialsError, GatewaySecrets, LinkKeys};
use bridge::gateway::LinkStatus;
use bridge::link::{check_endpoint, Assignment, LinkSecurity};
use bridge::proxy::{LinkShape, Proxy};
use bridge::router::RunRouter;
use bridge::seal::ClaimSecret;
use bridge::wire::WIRE_VERSION;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};
use swarm_model::messages::MESSAGE_FORMAT_VERSION;
use swarm_runtime::ipc::process_agents;

/// Which agents are served elsewhere, and how.
#[derive(Clone, Debug, PartialEq)]
pub struct RemoteRun {
    /// Scenario ids of the remote agents: whole agent processes.
    pub agents: Vec<u32>,
    /// Where the run's router listens (e.g. `tcp/0.0.0.0:7447`).
    pub link: String,
    /// Start one `orchestrator agents` command per remote agent process on this machine.
    pub launch_here: bool,
    /// With `launch_here`: put a relay that delays and loses between them and the router.
    pub shape: Option<LinkShape>,
    pub keys: LinkKeysSource,
}

/// Where a run's link keys come from.
#[derive(Clone, Debug, Default, PartialEq)]
pub enum LinkKeysSource {
    /// The run makes a key set of its own, and writes each remote's file in
    /// `<out>/link-keys/`.
    #[default]
    Made,
    /// A key set `orchestrator link-keys` wrote in this folder beforehand.
    Folder(PathBuf),
    /// No keys: plain TCP on a loopback address (`--insecure-link`).
    Insecure,
}

/// The agent processes `remote` names, checked: every agent known and named once, and no
/// process split between this host and another.
pub fn remote_processes(
    ids: &[u32],
    per_process: usize,
    processes: usize,
    remote: &[u32],
) -> Result<Vec<usize>, RemoteSetupError> {
    for (k, id) in remote.iter().enumerate() {
        if remote[..k].contains(id) {
            return Err(RemoteSetupError::DuplicateAgent { id: *id });
        }
        if !ids.contains(id) {
            return Err(RemoteSetupError::UnknownAgent {
                id: *id,
                ids: ids.to_vec(),
            });
        }
    }
    let mut out = Vec::new();
    for h in 0..processes {
        let members: Vec<u32> = process_agents(ids.len(), per_process, h)
            .map(|i| ids[i])
            .collect();
        let far = members.iter().filter(|id| remote.contains(id)).count();
        if far == members.len() {
            out.push(h);
        } else if far > 0 {
            return Err(RemoteSetupError::SplitProcess {
                process: h,
                members,
                per_process,
            });
        }
    }
    Ok(out)
}

/// The assignment every remote of the run gets, less its agent process and claim.
pub fn assignment_template(
    run_id: &str,
    scenario_text: &str,
    per_process: usize,
    null_controller: bool,
) -> Assignment {
    Assignment {
        run_id: run_id.to_string(),
        process: 0,
        agents: Vec::new(),
        agents_per_process: per_process,
        scenario_toml: scenario_text.to_string(),
        null_controller,
        message_format_version: MESSAGE_FORMAT_VERSION,
        wire_version: WIRE_VERSION,
        claim: 0,
        claim_key: String::new(),
    }
}

/// The address a gateway on this host dials for the router listening on `link`.
pub fn local_endpoint(link: &str) -> String {
    link.replacen("/0.0.0.0:", "/127.0.0.1:", 1)
        .replacen("/[::]:", "/[::1]:", 1)
}

fn socket_of(endpoint: &str) -> Result<SocketAddr, RemoteSetupError> {
    let addr = endpoint
        .strip_prefix("tcp/")
        .or_else(|| endpoint.strip_prefix("tls/"))
        .ok_or_else(|| RemoteSetupError::NotTcp {
            endpoint: endpoint.to_string(),
        })?;
    addr.parse().map_err(|source| RemoteSetupError::Address {
        addr: addr.to_string(),
        source,
    })
}

/// Why a run's remote agents or its link cannot be set up.
#[derive(Debug, thiserror::Error)]
pub enum RemoteSetupError {
    #[error("--remote-agents: agent {id} is not in the scenario (agents: {ids:?})")]
    UnknownAgent { id: u32, ids: Vec<u32> },
    #[error("--remote-agents: agent {id} is named twice")]
    DuplicateAgent { id: u32 },
    #[error(transparent)]
    Keys(#[from] CredentialsError),
    #[error("--remote-agents: agent process {process} processes agents {members:?} and only some are remote; at {per_process} agents per process, name all of them or none")]
    SplitProcess {
        process: usize,
        members: Vec<u32>,
        per_process: usize,
    },
    #[error("the link relay needs a tcp/ or tls/ endpoint, not {endpoint:?}")]
    NotTcp { endpoint: String },
    #[error("{addr:?} is not an address and port")]
    Address {
        addr: String,
        #[source]
        source: std::net::AddrParseError,
    },
    #[error(transparent)]
    Endpoint(bridge::link::LinkError),
    #[error("cannot open the run's link on {link}")]
    Router {
        link: String,
        #[source]
        source: bridge::link::LinkError,
    },
    #[error("cannot start the link relay")]
    Relay(#[source] std::io::Error),
    #[error("cannot locate the orchestrator binary")]
    CurrentExe(#[source] std::io::Error),
    #[error("cannot start the remote agents of process {process}")]
    Spawn {
        process: usize,
        #[source]
        source: std::io::Error,
    },
}

/// The link's side of a run while it goes.
pub struct RemoteLink {
    router: Option<RunRouter>,
    proxy: Option<Proxy>,
    children: Vec<Child>,
    spec: RemoteRun,
    remote_connect: String,
    security: LinkSecurityReport,
    opened: Instant,
}

/// The folders a run's link writes into.
pub struct LinkFolders<'a> {
    /// The run's output folder: a key set the run makes goes to `link-keys/` in it.
    pub out: &'a Path,
    /// The run's private hand-over folder: each gateway's secrets.
    pub status_dir: &'a Path,
}

/// The run's keys and each party's credentials: made, read, or none on an insecure link.
fn link_keys(
    spec: &RemoteRun,
    processes: &[usize],
    folders: &LinkFolders,
) -> Result<(Option<LinkKeys>, Option<PathBuf>), RemoteSetupError> {
    Ok(match &spec.keys {
        LinkKeysSource::Insecure => (None, None),
        LinkKeysSource::Made => {
            let keys = LinkKeys::generate(processes)?;
            let dir = folders.out.join("link-keys");
            keys.write(&dir)?;
            (Some(keys), Some(dir))
        }
        LinkKeysSource::Folder(dir) => (Some(LinkKeys::read(dir, processes)?), Some(dir.clone())),
    })
}

/// Hands each gateway the run's claim secret and its credentials, readable by its owner only.
fn write_gateway_secrets(
    processes: &[usize],
    keys: Option<&LinkKeys>,
    secret: &ClaimSecret,
    status_dir: &Path,
) -> Result<(), RemoteSetupError> {
    for &p in processes {
        GatewaySecrets {
            process: p,
            claim_secret: secret.to_hex(),
            credentials: keys.map(|k| k.gateways[&p].clone()),
        }
        .write(&GatewaySecrets::path(status_dir, p))?;
    }
    Ok(())
}

impl RemoteLink {
    /// Opens the router with the run's keys and, with `launch_here`, starts the relay and the
    /// remote commands.
    pub fn open(
        spec: &RemoteRun,
        template: Assignment,
        slots: Vec<(usize, Vec<u32>)>,
        folders: &LinkFolders,
    ) -> Result<RemoteLink, RemoteSetupError> {
        let processes: Vec<usize> = slots.iter().map(|(h, _)| *h).collect();
        let (keys, keys_dir) = link_keys(spec, &processes, folders)?;
        let check = match &keys {
            Some(k) => LinkSecurity::Tls {
                credentials: Box::new(k.router.clone()),
                access: None,
            },
            None => LinkSecurity::Insecure,
        };
        check_endpoint(&spec.link, &check).map_err(RemoteSetupError::Endpoint)?;
        let secret = ClaimSecret::generate();
        write_gateway_secrets(&processes, keys.as_ref(), &secret, folders.status_dir)?;
        let router_credentials: Option<&Credentials> = keys.as_ref().map(|k| &k.router);
        let router = RunRouter::open(&spec.link, template, slots, router_credentials, secret)
            .map_err(|source| RemoteSetupError::Router {
                link: spec.link.clone(),
                source,
            })?;
        let security = LinkSecurityReport {
            tls: keys.is_some(),
            ca_fingerprint: keys.as_ref().map(|k| k.ca_fingerprint.clone()),
            remote_credentials: match &keys_dir {
                Some(dir) => processes
                    .iter()
                    .map(|&p| LinkKeys::remote_path(dir, p))
                    .collect(),
                None => Vec::new(),
            },
            forged_batches: 0,
            superseded_batches: 0,
        };
        let mut link = RemoteLink {
            router: Some(router),
            proxy: None,
            children: Vec::new(),
            spec: spec.clone(),
            remote_connect: local_endpoint(&spec.link),
            security,
            opened: Instant::now(),
        };
        if spec.launch_here {
            link.start_relay()?;
            link.launch_remotes(&processes)?;
        }
        Ok(link)
    }

    /// How remote hosts reach the run and with which keys, for the terminal.
    pub fn security(&self) -> &LinkSecurityReport {
        &self.security
    }

    fn start_relay(&mut self) -> Result<(), RemoteSetupError> {
        let Some(shape) = self.spec.shape else {
            return Ok(());
        };
        let upstream = socket_of(&self.remote_connect)?;
        let loopback = SocketAddr::from(([127, 0, 0, 1], 0));
        let proxy =
            Proxy::start(loopback, upstream, shape, 0x5eed).map_err(RemoteSetupError::Relay)?;
        let protocol = self.remote_connect.split('/').next().unwrap_or("tcp");
        self.remote_connect = format!("{protocol}/{}", proxy.addr());
        self.proxy = Some(proxy);
        Ok(())
    }

    /// One `orchestrator agents` command per remote agent process, on this machine.
    fn launch_remotes(&mut self, processes: &[usize]) -> Result<(), RemoteSetupError> {
        let exe = std::env::current_exe().map_err(RemoteSetupError::CurrentExe)?;
        for (k, &h) in processes.iter().enumerate() {
            let mut cmd = Command::new(&exe);
            cmd.args(["agents", "--connect", &self.remote_connect, "--quiet"]);
            match self.security.remote_credentials.get(k) {
                Some(file) => cmd.arg("--credentials").arg(file),
                None => cmd.args(["--insecure-link", "--process", &h.to_string()]),
            };
            // They go with the orchestrator, even one killed outright.
            // SAFETY: prctl with integer arguments is async-signal-safe.
            unsafe {
                use std::os::unix::process::CommandExt;
                cmd.pre_exec(|| {
                    libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM as libc::c_ulong);
                    Ok(())
                });
            }
            let child = cmd
                .stdin(Stdio::null())
                .spawn()
                .map_err(|source| RemoteSetupError::Spawn { process: h, source })?;
            self.children.push(child);
        }
        Ok(())
    }

    /// Tells the remote hosts the run is over, reaps those started here, and reports.
    pub fn finish(mut self, status_dir: &Path) -> RemoteReport {
        let wall = self.opened.elapsed().as_secs_f64().max(1e-9);
        let slots = self.router.take().map_or(Vec::new(), RunRouter::finish);
        let deadline = Instant::now() + Duration::from_secs(3);
        for child in &mut self.children {
            while Instant::now() < deadline {
                if let Ok(Some(_)) = child.try_wait() {
                    break;
                }
                std::thread::sleep(Duration::from_millis(10));
            }
            if let Ok(None) = child.try_wait() {
                let _ = child.kill();
                let _ = child.wait();
            }
        }
        let processes: Vec<RemoteProcessReport> = slots
            .into_iter()
            .map(|slot| RemoteProcessReport {
                gateway: LinkStatus::read(&LinkStatus::path(status_dir, slot.process)).ok(),
                slot,
            })
            .collect();
        let mut security = self.security.clone();
        for g in processes.iter().filter_map(|h| h.gateway.as_ref()) {
            security.forged_batches += g.forged_batches;
            security.superseded_batches += g.superseded_batches;
        }
        let relay = self.proxy.take().map(|p| RelayReport {
            shape: self.spec.shape.map(|s| s.to_string()).unwrap_or_default(),
            counts: p.counts(),
        });
        let bytes = match &relay {
            Some(r) => r.counts.bytes_up + r.counts.bytes_down,
            None => processes
                .iter()
                .filter_map(|h| h.gateway.as_ref())
                .map(|g| g.bytes_in + g.bytes_out)
                .sum(),
        };
        RemoteReport {
            link: self.spec.link.clone(),
            remote_connect: self.remote_connect.clone(),
            agents: self.spec.agents.clone(),
            processes,
            relay,
            link_bytes_per_s: bytes as f64 / wall,
            security,
        }
    }
}

/// However the run ended, no remote command started here outlives it.
impl Drop for RemoteLink {
    fn drop(&mut self) {
        for child in &mut self.children {
            if let Ok(None) = child.try_wait() {
                let _ = child.kill();
                let _ = child.wait();
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn remote_agents_must_fill_whole_agent_processes() {
        let ids = [1, 2, 3, 4, 5];
        assert_eq!(remote_processes(&ids, 1, 5, &[2, 5]).unwrap(), vec![1, 4]);
        assert_eq!(
            remote_processes(&ids, 2, 3, &[3, 4, 5]).unwrap(),
            vec![1, 2]
        );
        let split = remote_processes(&ids, 2, 3, &[4]).unwrap_err().to_string();
        assert!(
            split.contains("agent process 1") && split.contains("[3, 4]"),
            "{split}"
        );
        let unknown = remote_processes(&ids, 1, 5, &[9]).unwrap_err().to_string();
        assert!(unknown.contains("agent 9"), "{unknown}");
    }

    #[test]
    fn a_gateway_dials_the_loopback_address_of_a_router_on_every_interface() {
        assert_eq!(local_endpoint("tcp/0.0.0.0:7447"), "tcp/127.0.0.1:7447");
        assert_eq!(local_endpoint("tcp/10.0.0.2:7447"), "tcp/10.0.0.2:7447");
    }
}
