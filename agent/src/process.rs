//! What every process that stands for an agent process does alike (the `agent` binary and the
//! `gateway` of the bridge crate, which takes its place for a remote one), and
//! [`agent_main`], the whole of an agent binary: the project's own `agent` is
//! `agent_main(&PaperControllers)`, and a binary of yours with your own factory is run by
//! `orchestrator run --agent-binary`.

use crate::factory::{ControllerFactory, NullControllers};
use crate::server::{wake_timeout, AgentServer, ServeCounts, ServerError};
use crate::status::{ProcessStatus, Startup, PROCESS_STATUS_SCHEMA_VERSION};
use clap::Parser;
use std::ops::Range;
use std::time::Duration;
use swarm_model::{Scenario, ScenarioError};
use swarm_runtime::files::FileError;
use swarm_runtime::ipc::{self, process_agents, IpcError, RunServices};
use swarm_runtime::process::ProcessArgs;
use swarm_runtime::{realtime, signals};

/// Why an agent process could not start or finish.
#[derive(Debug, thiserror::Error)]
pub enum ProcessError {
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// `--process` names no agent process of the run.
    #[error("--process {process} is out of range: {agents} agents at {per_process} per process make {processes} processes")]
    NoSuchProcess {
        process: usize,
        agents: usize,
        per_process: u32,
        processes: usize,
    },
    #[error(transparent)]
    Ipc(#[from] IpcError),
    /// The agents could not connect to physics's services.
    #[error("agents {ids:?} could not connect")]
    Connect {
        ids: Vec<u32>,
        #[source]
        source: ServerError,
    },
    #[error(transparent)]
    Status(#[from] FileError),
}

/// Quiets iceoryx2, stops on SIGTERM/SIGINT and with the parent, runs `run`, and on an error
/// prints its whole chain after `label` and exits with code 1.
pub fn run_main<E: Into<Box<dyn std::error::Error>>>(
    label: &str,
    run: impl FnOnce() -> Result<(), E>,
) {
    ipc::quiet_logging();
    signals::install_stop_handler();
    signals::exit_with_parent();
    if let Err(e) = run() {
        let e: Box<dyn std::error::Error> = e.into();
        eprintln!("{label}: {}", swarm_model::errors::DisplayChain(e.as_ref()));
        std::process::exit(1);
    }
}

/// Agent process `process` of a run: its scenario, its agents and the run's services.
pub struct AgentProcess {
    pub scenario: Scenario,
    /// Its agents' indices in the scenario, and their ids.
    pub indices: Range<usize>,
    pub ids: Vec<u32>,
    pub services: RunServices,
}

impl AgentProcess {
    /// Reads the scenario and checks that the run has an agent process `process`.
    pub fn open(p: &ProcessArgs, process: usize) -> Result<AgentProcess, ProcessError> {
        let scenario = swarm_runtime::files::read_validated_scenario(&p.scenario)?;
        let n = scenario.agents.len();
        let shape = p.shape(n);
        if process >= shape.processes {
            return Err(ProcessError::NoSuchProcess {
                process,
                agents: n,
                per_process: p.agents_per_process,
                processes: shape.processes,
            });
        }
        let indices = process_agents(n, p.agents_per_process(), process);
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

/// The flags of an agent binary (the orchestrator passes them).
#[derive(Parser, Debug)]
#[command(
    name = "agent",
    version,
    about = "An agent controller process of the swarm (started by `orchestrator run`)."
)]
pub struct AgentArgs {
    #[command(flatten)]
    pub process: ProcessArgs,
    /// Which agent process this is (0-based); with `--agents-per-process` it picks the agents.
    #[arg(long = "process")]
    pub index: usize,
    /// Answer with zero inputs without computing (runtime-overhead benchmarks).
    #[arg(long)]
    pub null_controller: bool,
}

/// The whole of an agent binary: parses its flags, builds its controllers with `factory`
/// (or null ones with `--null-controller`), serves physics until SIGTERM/SIGINT or its
/// parent's death, and exits with code 1 and the error's chain if it cannot.
pub fn agent_main(factory: &dyn ControllerFactory) {
    let main_ns = swarm_runtime::clock::now_ns();
    let args = AgentArgs::parse();
    let factory = if args.null_controller {
        &NullControllers
    } else {
        factory
    };
    run_main(&format!("agent process {}", args.index), || {
        serve(&args, factory, main_ns)
    });
}

fn serve(
    args: &AgentArgs,
    factory: &dyn ControllerFactory,
    main_ns: u64,
) -> Result<(), ProcessError> {
    let p = &args.process;
    let AgentProcess {
        scenario,
        indices,
        ids,
        services,
    } = AgentProcess::open(p, args.index)?;
    let mut server = AgentServer::connect(
        &scenario,
        &services,
        args.index,
        indices,
        factory,
        p.connect_timeout(),
    )
    .map_err(|source| ProcessError::Connect {
        ids: ids.clone(),
        source,
    })?;
    let startup = Startup {
        main_ns,
        connected_ns: swarm_runtime::clock::now_ns(),
    };
    let rt = realtime::apply(&format!("agents-{}", args.index), &p.realtime.request());
    let status_path = ProcessStatus::path(&p.status_dir, args.index);
    let write_status = |counts: ServeCounts, finished: bool| {
        ProcessStatus {
            schema_version: PROCESS_STATUS_SCHEMA_VERSION,
            process: args.index,
            agents: ids.clone(),
            realtime: rt.clone(),
            counts,
            finished,
            startup: Some(startup),
        }
        .write(&status_path)
    };
    write_status(server.counts, false)?;
    let timeout = wake_timeout(Duration::from_secs_f64(scenario.simulation.dt));
    while !signals::stop_requested() {
        server.serve_once(timeout);
    }
    write_status(server.counts, true)?;
    Ok(())
}
