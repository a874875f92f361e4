//! What every process that stands for an agent process does alike: the `agent` binary and
//! the `gateway` (bridge crate), which takes its place for a remote one.

use anyhow::Result;
use std::ops::Range;
use swarm_model::Scenario;
use swarm_runtime::ipc::{self, host_agents, RunServices};
use swarm_runtime::process::ProcessArgs;
use swarm_runtime::signals;

/// Quiets iceoryx2, stops on SIGTERM/SIGINT and with the parent, runs `run`, and on an error
/// prints its whole chain after `label` and exits with code 1.
pub fn run_main(label: &str, run: impl FnOnce() -> Result<()>) {
    ipc::quiet_logging();
    signals::install_stop_handler();
    signals::exit_with_parent();
    if let Err(e) = run() {
        eprintln!("{label}: {e:#}");
        std::process::exit(1);
    }
}

/// Agent process `host` of a run: its scenario, its agents and the run's services.
pub struct AgentProcess {
    pub scenario: Scenario,
    /// Its agents' indices in the scenario, and their ids.
    pub indices: Range<usize>,
    pub ids: Vec<u32>,
    pub services: RunServices,
}

impl AgentProcess {
    /// Reads the scenario and checks that the run has an agent process `host`.
    pub fn open(p: &ProcessArgs, host: usize) -> Result<AgentProcess> {
        let scenario = Scenario::from_path(&p.scenario)?;
        let n = scenario.agents.len();
        let shape = p.shape(n);
        anyhow::ensure!(
            host < shape.hosts,
            "--host {host} is out of range: {n} agents at {} per process make {} processes",
            p.agents_per_process,
            shape.hosts
        );
        let indices = host_agents(n, p.agents_per_process(), host);
        let ids = indices.clone().map(|i| scenario.agents[i].id).collect();
        let services = RunServices::new(&p.run_id, shape)?;
        Ok(AgentProcess {
            scenario,
            indices,
            ids,
            services,
        })
    }
}
