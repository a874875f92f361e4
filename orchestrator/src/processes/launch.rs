//! Starts a run's processes (one physics, one per group of agents): the plan, the binaries, the
//! command lines, and stopping the agents at the end. Supervising them is `supervise.rs`.

pub use crate::contract::process::AgentDeath;

use crate::contract::restart::liveness_every;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};
use swarm_recording::RecordMode;
use swarm_runtime::ipc::{process_agents, process_count};
use swarm_runtime::process::ProcessArgs;
use swarm_runtime::realtime::RealtimeArgs;

/// Why a run's processes could not be started.
#[derive(Debug, thiserror::Error)]
pub enum LaunchError {
    /// The orchestrator cannot tell where its own binary is.
    #[error("cannot locate the orchestrator binary")]
    CurrentExe {
        #[source]
        source: std::io::Error,
    },
    /// The orchestrator binary's path has no parent folder.
    #[error("{} has no parent folder", exe.display())]
    NoBinDir { exe: PathBuf },
    /// A sibling binary is missing.
    #[error("cannot find the `{name}` binary at {} (it is built next to the orchestrator by `cargo build --release`; SWARM_BIN_DIR overrides the folder)", path.display())]
    MissingBinary { name: &'static str, path: PathBuf },
    /// `--agent-binary` names no file.
    #[error("--agent-binary {}: no such file (build your agent binary first)", path.display())]
    MissingAgentBinary { path: PathBuf },
    /// The operating system refused to start a process.
    #[error("cannot start {what}")]
    Spawn {
        what: String,
        #[source]
        source: std::io::Error,
    },
}

/// How a run is launched.
#[derive(Clone, Debug)]
pub struct LaunchPlan {
    /// The run's scenario file, which a recording attaches.
    pub scenario_path: PathBuf,
    /// What the run's processes read: the same scenario as JSON
    /// ([`swarm_runtime::files::write_scenario_handover`]), or the file itself.
    pub handover_path: PathBuf,
    pub run_id: String,
    pub out: PathBuf,
    pub status_dir: PathBuf,
    pub agents: Vec<u32>,
    pub agents_per_process: usize,
    pub lockstep: bool,
    pub deadline_us: Option<u64>,
    pub spin_us: u64,
    pub safe_stop_after: u32,
    /// The supervisor's hang threshold, which sets how often physics rewrites its liveness.
    pub hang_after: Duration,
    pub connect_timeout: Duration,
    pub null_controller: bool,
    /// The agent binary, when not `agent` in `bin_dir`.
    pub agent_binary: Option<PathBuf>,
    /// Core of physics and of each agent process (`None`: not pinned).
    pub physics_core: Option<usize>,
    pub agent_cores: Vec<Option<usize>>,
    pub fifo_priority: Option<i32>,
    pub lock_memory: bool,
    /// Folder holding the `physics` and `agent` binaries.
    pub bin_dir: PathBuf,
    /// The tick period (ns), to count an agent's silence in ticks.
    pub period_ns: u64,
    /// Whether physics writes `recording.mcap`.
    pub record: Option<RecordMode>,
    pub live: Option<swarm_live::LiveOptions>,
    /// Agent processes served on other hosts: a gateway stands in for each, connected to the
    /// run's Zenoh router at `link` (as this host reaches it).
    pub remote_processes: Vec<usize>,
    pub link: Option<String>,
}

impl LaunchPlan {
    pub fn processes(&self) -> usize {
        process_count(self.agents.len(), self.agents_per_process)
    }

    /// Which core physics and each agent run on, for explaining misses.
    pub fn run_cores(&self) -> crate::analysis::misses::RunCores {
        let n = self.agents.len();
        crate::analysis::misses::RunCores {
            physics: self.physics_core,
            agents: (0..self.processes())
                .flat_map(|h| {
                    let core = self.agent_cores.get(h).copied().flatten();
                    process_agents(n, self.agents_per_process, h).map(move |a| (a, core))
                })
                .map(|(a, core)| (self.agents[a], core))
                .collect(),
            remote: self
                .remote_processes
                .iter()
                .flat_map(|&h| self.process_ids(h))
                .collect(),
        }
    }

    /// The flags every process of the run shares, for a process pinned to `core`.
    fn process_args(&self, core: Option<usize>) -> ProcessArgs {
        ProcessArgs {
            scenario: self.handover_path.clone(),
            run_id: self.run_id.clone(),
            status_dir: self.status_dir.clone(),
            agents_per_process: self.agents_per_process as u32,
            connect_timeout_ms: self.connect_timeout.as_millis() as u64,
            realtime: RealtimeArgs {
                core,
                fifo_priority: self.fifo_priority,
                lock_memory: self.lock_memory,
            },
        }
    }

    pub fn process_ids(&self, process: usize) -> Vec<u32> {
        process_agents(self.agents.len(), self.agents_per_process, process)
            .map(|i| self.agents[i])
            .collect()
    }
}

/// The folder of the running orchestrator, where cargo puts the sibling binaries;
/// `SWARM_BIN_DIR` overrides it.
pub fn default_bin_dir() -> Result<PathBuf, LaunchError> {
    if let Some(dir) = std::env::var_os("SWARM_BIN_DIR") {
        return Ok(PathBuf::from(dir));
    }
    let exe = std::env::current_exe().map_err(|source| LaunchError::CurrentExe { source })?;
    exe.parent()
        .map(Path::to_path_buf)
        .ok_or(LaunchError::NoBinDir { exe: exe.clone() })
}

fn binary(dir: &Path, name: &'static str) -> Result<PathBuf, LaunchError> {
    let path = dir.join(name);
    if path.is_file() {
        Ok(path)
    } else {
        Err(LaunchError::MissingBinary { name, path })
    }
}

/// The binary the agent processes run: the one the run names, or `agent` beside physics.
fn agent_binary(plan: &LaunchPlan) -> Result<PathBuf, LaunchError> {
    match &plan.agent_binary {
        Some(path) if path.is_file() => Ok(path.clone()),
        Some(path) => Err(LaunchError::MissingAgentBinary { path: path.clone() }),
        None => binary(&plan.bin_dir, "agent"),
    }
}

/// An exit status as people say it: `exit code 3`, `killed by signal 9`.
pub fn describe(status: ExitStatus) -> String {
    use std::os::unix::process::ExitStatusExt;
    match (status.code(), status.signal()) {
        (Some(code), _) => format!("exit code {code}"),
        (None, Some(sig)) => format!("killed by signal {sig}"),
        _ => "unknown status".to_string(),
    }
}

pub(crate) fn signal(child: &Child, sig: i32) {
    // SAFETY: kill(2) on our own child's pid, which we have not reaped yet.
    unsafe { libc::kill(child.id() as libc::pid_t, sig) };
}

fn spawn(mut cmd: Command, what: &str) -> Result<Child, LaunchError> {
    cmd.stdin(Stdio::null());
    cmd.spawn().map_err(|source| LaunchError::Spawn {
        what: what.to_string(),
        source,
    })
}

/// Starts the physics process.
pub(crate) fn spawn_physics(plan: &LaunchPlan) -> Result<Child, LaunchError> {
    let mut cmd = Command::new(binary(&plan.bin_dir, "physics")?);
    cmd.args(plan.process_args(plan.physics_core).to_args())
        .arg("--scenario-text")
        .arg(&plan.scenario_path)
        .arg("--out")
        .arg(&plan.out)
        .args(["--safe-stop-after", &plan.safe_stop_after.to_string()])
        .args([
            "--liveness-every-ms",
            &liveness_every(plan.hang_after).as_millis().to_string(),
        ]);
    if plan.lockstep {
        cmd.arg("--lockstep");
    }
    if let Some(d) = plan.deadline_us {
        cmd.args(["--deadline-us", &d.to_string()]);
    }
    if plan.spin_us > 0 {
        cmd.args(["--spin-us", &plan.spin_us.to_string()]);
    }
    if let Some(mode) = plan.record {
        cmd.args(["--record", &mode.to_string()]);
    }
    if let Some(live) = plan.live {
        cmd.args(["--live", &live.address.to_string()])
            .args(["--live-rate-hz", &live.rate_hz.to_string()]);
    }
    spawn(cmd, "the physics process")
}

/// Starts agent process `process` (or, for a remote one, its gateway); a restart runs exactly the
/// same command.
pub(crate) fn spawn_agent(plan: &LaunchPlan, process: usize) -> Result<Child, LaunchError> {
    if let (true, Some(link)) = (plan.remote_processes.contains(&process), &plan.link) {
        let mut cmd = Command::new(binary(&plan.bin_dir, "gateway")?);
        cmd.args(
            plan.process_args(plan.agent_cores.get(process).copied().flatten())
                .to_args(),
        )
        .args(["--process", &process.to_string(), "--link", link])
        .arg("--link-secrets")
        .arg(bridge::credentials::GatewaySecrets::path(
            &plan.status_dir,
            process,
        ));
        return spawn(
            cmd,
            &format!("the gateway of remote agent process {process}"),
        );
    }
    let mut cmd = Command::new(agent_binary(plan)?);
    cmd.args(
        plan.process_args(plan.agent_cores.get(process).copied().flatten())
            .to_args(),
    )
    .args(["--process", &process.to_string()]);
    if plan.null_controller {
        cmd.arg("--null-controller");
    }
    spawn(cmd, &format!("agent process {process}"))
}

/// Checks that both binaries are there before anything starts.
pub(crate) fn check_binaries(plan: &LaunchPlan) -> Result<(), LaunchError> {
    binary(&plan.bin_dir, "physics")?;
    agent_binary(plan)?;
    if !plan.remote_processes.is_empty() {
        binary(&plan.bin_dir, "gateway")?;
    }
    Ok(())
}

/// SIGTERM to every agent process still running, SIGKILL after 3 s; reaps them all.
/// Returns the hosts that had to be killed.
pub(crate) fn stop_agents(agents: &mut [Option<Child>]) -> Vec<usize> {
    for child in agents.iter().flatten() {
        signal(child, libc::SIGTERM);
    }
    let deadline = Instant::now() + Duration::from_secs(3);
    let mut killed = Vec::new();
    for (h, slot) in agents.iter_mut().enumerate() {
        let Some(child) = slot else { continue };
        loop {
            if let Ok(Some(_)) = child.try_wait() {
                break;
            }
            if Instant::now() >= deadline {
                let _ = child.kill();
                let _ = child.wait();
                killed.push(h);
                break;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        *slot = None;
    }
    killed
}
