//! A run with agents on other hosts: which agent processes are remote, the run's Zenoh router,
//! the remote `agents` commands started here for loopback tests and benchmarks (optionally
//! behind a delaying, lossy relay), and what the run reports of its link.

pub use crate::contract::remote::{RelayReport, RemoteProcessReport, RemoteReport};

use bridge::gateway::LinkStatus;
use bridge::link::{check_endpoint, Assignment};
use bridge::proxy::{LinkShape, Proxy};
use bridge::router::RunRouter;
use bridge::wire::WIRE_VERSION;
use std::net::SocketAddr;
use std::path::Path;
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
}

/// The agent processes `remote` names, checked: every agent known, and no process split
/// between this host and another.
pub fn remote_hosts(
    ids: &[u32],
    per_process: usize,
    processes: usize,
    remote: &[u32],
) -> Result<Vec<usize>, RemoteSetupError> {
    for id in remote {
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

/// The address a gateway on this host dials for the router listening on `link`.
pub fn local_endpoint(link: &str) -> String {
    link.replacen("/0.0.0.0:", "/127.0.0.1:", 1)
        .replacen("/[::]:", "/[::1]:", 1)
}

fn socket_of(endpoint: &str) -> Result<SocketAddr, RemoteSetupError> {
    let addr = endpoint
        .strip_prefix("tcp/")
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
    #[error("--remote-agents: agent process {process} processes agents {members:?} and only some are remote; at {per_process} agents per process, name all of them or none")]
    SplitProcess {
        process: usize,
        members: Vec<u32>,
        per_process: usize,
    },
    #[error("the link relay needs a tcp/ endpoint, not {endpoint:?}")]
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
    opened: Instant,
}

impl RemoteLink {
    /// Opens the router and, with `launch_here`, starts the relay and the remote commands.
    pub fn open(
        spec: &RemoteRun,
        run_id: &str,
        scenario_text: &str,
        per_process: usize,
        slots: Vec<(usize, Vec<u32>)>,
        null_controller: bool,
    ) -> Result<RemoteLink, RemoteSetupError> {
        check_endpoint(&spec.link).map_err(RemoteSetupError::Endpoint)?;
        let template = Assignment {
            run_id: run_id.to_string(),
            process: 0,
            agents: Vec::new(),
            agents_per_process: per_process,
            scenario_toml: scenario_text.to_string(),
            null_controller,
            message_format_version: MESSAGE_FORMAT_VERSION,
            wire_version: WIRE_VERSION,
        };
        let processes: Vec<usize> = slots.iter().map(|(h, _)| *h).collect();
        let router = RunRouter::open(&spec.link, template, slots).map_err(|source| {
            RemoteSetupError::Router {
                link: spec.link.clone(),
                source,
            }
        })?;
        let mut remote_connect = local_endpoint(&spec.link);
        let proxy = match (spec.launch_here, spec.shape) {
            (true, Some(shape)) => {
                let upstream = socket_of(&remote_connect)?;
                let loopback = SocketAddr::from(([127, 0, 0, 1], 0));
                let proxy = Proxy::start(loopback, upstream, shape, 0x5eed)
                    .map_err(RemoteSetupError::Relay)?;
                remote_connect = format!("tcp/{}", proxy.addr());
                Some(proxy)
            }
            _ => None,
        };
        let mut children = Vec::new();
        if spec.launch_here {
            let exe = std::env::current_exe().map_err(RemoteSetupError::CurrentExe)?;
            for h in processes {
                let child = Command::new(&exe)
                    .args(["agents", "--connect", &remote_connect, "--process"])
                    .arg(h.to_string())
                    .arg("--quiet")
                    .stdin(Stdio::null())
                    .spawn()
                    .map_err(|source| RemoteSetupError::Spawn { process: h, source })?;
                children.push(child);
            }
        }
        Ok(RemoteLink {
            router: Some(router),
            proxy,
            children,
            spec: spec.clone(),
            remote_connect,
            opened: Instant::now(),
        })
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
        assert_eq!(remote_hosts(&ids, 1, 5, &[2, 5]).unwrap(), vec![1, 4]);
        assert_eq!(remote_hosts(&ids, 2, 3, &[3, 4, 5]).unwrap(), vec![1, 2]);
        let split = remote_hosts(&ids, 2, 3, &[4]).unwrap_err().to_string();
        assert!(
            split.contains("agent process 1") && split.contains("[3, 4]"),
            "{split}"
        );
        let unknown = remote_hosts(&ids, 1, 5, &[9]).unwrap_err().to_string();
        assert!(unknown.contains("agent 9"), "{unknown}");
    }

    #[test]
    fn a_gateway_dials_the_loopback_address_of_a_router_on_every_interface() {
        assert_eq!(local_endpoint("tcp/0.0.0.0:7447"), "tcp/127.0.0.1:7447");
        assert_eq!(local_endpoint("tcp/10.0.0.2:7447"), "tcp/10.0.0.2:7447");
    }
}
