//! Command-line types. `main.rs` dispatches; each subcommand lives in its own module.

use clap::{Parser, Subcommand};
use std::path::PathBuf;
use swarm_model::scenario::Actuation;
use swarm_recording::RecordMode;

#[derive(Parser, Debug)]
#[command(
    name = "orchestrator",
    version,
    about = "Rigidity-aware bearing formation tracking (reach-CBF QP): validate scenarios and run swarms.",
    long_about = "Rigidity-aware bearing formation tracking (reach-CBF QP): validate scenarios and run swarms.\n\
                  Without a subcommand, simulates the paper's case (iii) (embedded) into out/paper-case-iii."
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Option<Command>,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Run the whole swarm in one process and write report.json, timeseries.csv and plots.
    Sim(SimArgs),
    /// Run the swarm as processes over iceoryx2: one physics process, one process per agent
    /// (or per group of agents); writes report.json, latency.json, .hgrm files and plots.
    Run(RunArgs),
    /// Real-time benchmark over processes: the null controller (runtime only) beside the full
    /// controller with each QP solver, same swarm, same rate; prints the table.
    Bench(BenchArgs),
    /// A long real-time run over processes with a status line every 10 s, memory and file
    /// checks, and pass/fail limits.
    Soak(SoakArgs),
    /// Write a bearing-rigid swarm scenario of any size (Henneberg growth, endless circle).
    Generate(GenerateArgs),
    /// Feed a recording's measurements to fresh controllers and compare every command bit for
    /// bit; exit 1 at the first divergence.
    Replay(ReplayArgs),
    /// Serve a run's remote agents on this host: claim an agent process from the run's router
    /// and run its controllers until the run ends.
    Agents(AgentsArgs),
    /// Make a run's link keys beforehand: a file for the physics host and one per remote
    /// agent process, to hand to the host that serves it (then `run --link-keys DIR`).
    LinkKeys(LinkKeysArgs),
    /// Run a scenario over a grid (or random draws) of field values, in process on the
    /// machine's cores: sweep.csv (one row per run, failed runs with their error) and sweep.png.
    Sweep(SweepArgs),
    /// Check a scenario against every rule and print its reference assignment.
    Validate {
        /// Scenario TOML file.
        scenario: PathBuf,
    },
}

#[derive(clap::Args, Debug)]
pub struct LinkKeysArgs {
    /// Scenario TOML file (default: the embedded paper case (iii)).
    pub scenario: Option<PathBuf>,
    /// The agents the run will serve on other hosts, as `run --remote-agents` takes them.
    #[arg(long, value_delimiter = ',', required = true)]
    pub remote_agents: Vec<u32>,
    /// As the run will have it.
    #[arg(long, default_value = "auto", value_parser = parse_agents_per_process)]
    pub agents_per_process: AgentsPerProcess,
    /// Folder to write the key set into (its files readable by their owner only).
    #[arg(long)]
    pub out: PathBuf,
}

#[derive(clap::Args, Debug)]
pub struct AgentsArgs {
    /// The run's link endpoint, as this host reaches it (e.g. tls/10.0.0.1:7447).
    #[arg(long)]
    pub connect: String,
    /// This host's link credentials: the `remote-<p>.toml` the run wrote (in <out>/link-keys)
    /// or `orchestrator link-keys` made. They name the agent process this host serves.
    #[arg(long, required_unless_present = "insecure_link")]
    pub credentials: Option<PathBuf>,
    /// Join a run whose link is plain TCP on loopback (its --insecure-link).
    #[arg(long, conflicts_with = "credentials")]
    pub insecure_link: bool,
    /// Serve this agent process of the run (default: the one the credentials name, or, on an
    /// insecure link, any the run has not given out).
    #[arg(long)]
    pub process: Option<usize>,
    /// How long to keep asking the run for agents, in seconds.
    #[arg(long, default_value_t = 60.0)]
    pub claim_timeout_s: f64,
    /// Stop serving (with an error) after this many seconds without a measurement: the run
    /// ended without saying so, or the link stayed down.
    #[arg(long, default_value_t = 60.0)]
    pub idle_timeout_s: f64,
    /// Pin the serving thread to this core.
    #[arg(long)]
    pub core: Option<usize>,
    /// SCHED_FIFO priority of the serving thread (1-99).
    #[arg(long, value_parser = clap::value_parser!(i32).range(1..=99))]
    pub fifo_priority: Option<i32>,
    /// Print nothing but errors.
    #[arg(long, short)]
    pub quiet: bool,
}

#[derive(clap::Args, Debug, Default)]
pub struct SimArgs {
    /// Scenario TOML file; default: the paper's case (iii), embedded.
    pub scenario: Option<PathBuf>,
    /// Output folder; default: out/<scenario name>.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Skip trajectories.png and errors.png.
    #[arg(long)]
    pub no_plots: bool,
    /// No progress or summary on the terminal.
    #[arg(long, short)]
    pub quiet: bool,
    /// Write recording.mcap: `full` (every tick) or `blackbox=10s` (the 10 s around each fault).
    #[arg(long)]
    pub record: Option<RecordMode>,
    /// When a tick's command acts: `at-sample` (the tick it answers) or `next-tick`
    /// (time-triggered: the next release); default: the scenario's `simulation.actuation`.
    #[arg(long, value_parser = parse_actuation)]
    pub actuation: Option<Actuation>,
    /// Fail when two robots, or a robot and an obstacle, came within the scenario's
    /// `[safety]` radius on any tick (the scenario must have `[safety]`).
    #[arg(long)]
    pub require_safe: bool,
    #[command(flatten)]
    pub live: LiveArgs,
    /// Simulated seconds per second of wall time (1: real time, to watch it live); default: as
    /// fast as it goes.
    #[arg(long)]
    pub pace: Option<f64>,
}

/// The live view's flags.
#[derive(clap::Args, Debug, Clone)]
pub struct LiveArgs {
    /// Serve the run live over the Foxglove WebSocket protocol at ADDR (default
    /// 127.0.0.1:8765; loopback only): in Foxglove, Open connection, ws://ADDR.
    #[arg(long, num_args = 0..=1, default_missing_value = "127.0.0.1:8765", value_name = "ADDR")]
    pub live: Option<std::net::SocketAddr>,
    /// Frames per second of wall time the live view sends.
    #[arg(long, default_value_t = 30.0)]
    pub live_rate_hz: f64,
}

impl LiveArgs {
    /// The live view asked for, if any, checked (loopback, a display rate in range).
    pub fn options(&self) -> Result<Option<swarm_live::LiveOptions>, swarm_live::LiveError> {
        let Some(address) = self.live else {
            return Ok(None);
        };
        let options = swarm_live::LiveOptions {
            address,
            rate_hz: self.live_rate_hz,
        };
        options.check()?;
        Ok(Some(options))
    }
}

impl Default for LiveArgs {
    fn default() -> LiveArgs {
        LiveArgs {
            live: None,
            live_rate_hz: 30.0,
        }
    }
}

#[derive(clap::Args, Debug)]
pub struct SweepArgs {
    /// Scenario TOML file; default: the paper's case (iii), embedded. Leave it out too when
    /// sweeping generated swarms (`--set generate.agents=16,64 --set seed=1..20`).
    pub scenario: Option<PathBuf>,
    /// FIELD=VALUES, repeatable: a dotted field of the scenario (`sensing.eta`,
    /// `agents.3.dynamics`) or of the generator (`generate.agents`, `seed`), and its values:
    /// `from:to:points` (evenly spaced, ends included), `from..to` (every integer), or `a,b,c`.
    #[arg(long = "set", value_name = "FIELD=VALUES", required = true)]
    pub set: Vec<String>,
    /// Runs at once (default: the machine's cores).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// This many random draws instead of the grid: uniform in from:to, one of from..to or of
    /// a list.
    #[arg(long)]
    pub draws: Option<usize>,
    /// The draws' seed: the same seed, the same runs.
    #[arg(long, default_value_t = 1)]
    pub draw_seed: u64,
    /// The figure sweep.png shows (a column of sweep.csv).
    #[arg(long, default_value = "final.formation_error_mean")]
    pub plot: String,
    /// Output folder; default: out/sweep-<scenario name>.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// No progress or summary on the terminal.
    #[arg(long, short)]
    pub quiet: bool,
}

#[derive(clap::Args, Debug, Clone)]
pub struct ProcessArgs {
    /// When a tick's command acts: `at-sample` (the tick it answers, by the deadline) or
    /// `next-tick` (time-triggered: at the next release, which is then the default deadline);
    /// default: the scenario's `simulation.actuation`.
    #[arg(long, value_parser = parse_actuation)]
    pub actuation: Option<Actuation>,
    /// Agent controllers hosted by one agent process, or `auto`: one per process up to
    /// `max(8, cores)` agents, beyond that the agents shared evenly by that many processes.
    #[arg(long, default_value = "auto", value_parser = parse_agents_per_process)]
    pub agents_per_process: AgentsPerProcess,
    /// Command deadline after each tick's release, in microseconds (default: half the period,
    /// or the whole period with `next-tick` actuation).
    #[arg(long)]
    pub deadline_us: Option<u64>,
    /// Physics sleeps until this many microseconds before each release, then spins to it: the
    /// timer's wake-up lateness is spent before the release, for a core kept busy that long
    /// every period (0: sleep to the release).
    #[arg(long, default_value_t = 0)]
    pub spin_us: u64,
    /// Misses in a row after which physics brakes an agent to a safe stop.
    #[arg(long, default_value_t = 100, value_parser = clap::value_parser!(u32).range(1..))]
    pub safe_stop_after: u32,
    /// Seconds to wait for every process to connect.
    #[arg(long, default_value_t = 20.0)]
    pub connect_timeout_s: f64,
    /// What a failed agent process leads to: `on-failure` starts it again (its robots are
    /// held, then braked, meanwhile); `never` leaves it dead and fails the run.
    #[arg(long, value_enum, default_value_t = orchestrator::processes::supervise::RestartMode::OnFailure)]
    pub restart: orchestrator::processes::supervise::RestartMode,
    /// Failures allowed per agent process within any --restart-window-s; one more and it is
    /// given up: its robots stay braked and the run fails. A process that fails less often is
    /// restarted for as long as the run lasts.
    #[arg(long, default_value_t = 10)]
    pub max_restarts: u32,
    /// The window of --max-restarts, in seconds.
    #[arg(long, default_value_t = 60.0)]
    pub restart_window_s: f64,
    /// Wait before a restart, in milliseconds; doubled on failures in a row (up to 2 s).
    #[arg(long, default_value_t = 10)]
    pub restart_backoff_ms: u64,
    /// An alive agent process with none of its commands accepted for this long is hung: it is
    /// killed and restarted (one that waited for a CPU meanwhile is starved, and gets three
    /// times as long). Seconds, or 200ms, 1s, ...; `auto`: 40 % of the safe stop's horizon
    /// (--safe-stop-after ticks), so a hung process is replaced before its robots brake,
    /// within [max(30 ms, 2 ticks), 200 ms] (40 ms at 1 kHz).
    #[arg(long, default_value = "auto")]
    pub hang_after: String,
    /// Core for physics (default 0).
    #[arg(long)]
    pub physics_core: Option<usize>,
    /// Cores the agent processes are spread over, comma-separated (default: all, starting
    /// after physics's).
    #[arg(long, value_delimiter = ',')]
    pub agent_cores: Option<Vec<usize>>,
    /// Do not pin any process.
    #[arg(long, conflicts_with_all = ["physics_core", "agent_cores"])]
    pub no_pin: bool,
    /// SCHED_FIFO priority (1-99) for physics and agents; kernel RT throttling applies.
    #[arg(long, value_parser = clap::value_parser!(i32).range(1..=99))]
    pub fifo_priority: Option<i32>,
    /// Lock every process's memory (mlockall).
    #[arg(long)]
    pub lock_memory: bool,
    /// Write recording.mcap: `full` (every tick) or `blackbox=10s` (the 10 s around each
    /// fault), off physics's tick on its recorder thread.
    #[arg(long)]
    pub record: Option<RecordMode>,
    #[command(flatten)]
    pub live: LiveArgs,
    /// Agents served on other hosts over Zenoh, by scenario id, comma-separated (whole agent
    /// processes); each needs `orchestrator agents --connect <the link>` running there.
    #[arg(long, value_delimiter = ',')]
    pub remote_agents: Option<Vec<u32>>,
    /// Where the run's Zenoh router listens for remote hosts: a tls/ endpoint (TLS with mutual
    /// authentication; the run makes its keys), or tcp/ on loopback with --insecure-link.
    #[arg(long, default_value = "tls/127.0.0.1:7447")]
    pub link: String,
    /// The link's keys from this folder (`orchestrator link-keys` wrote it) instead of keys the
    /// run makes for itself in <out>/link-keys.
    #[arg(long, conflicts_with = "insecure_link")]
    pub link_keys: Option<PathBuf>,
    /// Plain TCP without authentication, on a loopback address only: anyone on this machine
    /// can then join, read and command the remote agents (benchmarks of the link's cost).
    #[arg(long)]
    pub insecure_link: bool,
    /// Start the remote agents' commands on this machine too (loopback tests and benchmarks).
    #[arg(long, requires = "remote_agents")]
    pub launch_remote: bool,
    /// With --launch-remote (or bench's --remote-counts): relay the link through a proxy that
    /// delays and loses, e.g.
    /// `delay=2ms,jitter=1ms,loss=0.01` (this kernel has no netem).
    #[arg(long, value_parser = parse_link_shape)]
    pub link_shape: Option<bridge::proxy::LinkShape>,
    /// Fail when the sensing margin the worst measured control-loop latency needs exceeds the
    /// scenario's delta_safe (it is always reported, and warned of).
    #[arg(long)]
    pub require_margin: bool,
}

impl ProcessArgs {
    /// Where the run's link keys come from.
    pub fn link_keys_source(&self) -> orchestrator::processes::remote::LinkKeysSource {
        use orchestrator::processes::remote::LinkKeysSource;
        match (&self.link_keys, self.insecure_link) {
            (_, true) => LinkKeysSource::Insecure,
            (Some(dir), false) => LinkKeysSource::Folder(dir.clone()),
            (None, false) => LinkKeysSource::Made,
        }
    }
}

fn parse_link_shape(s: &str) -> Result<bridge::proxy::LinkShape, String> {
    s.parse()
}

#[derive(clap::Args, Debug)]
pub struct RunArgs {
    /// Scenario TOML file; default: the paper's case (iii), embedded.
    pub scenario: Option<PathBuf>,
    /// Output folder; default: out/<scenario name>-run.
    #[arg(long)]
    pub out: Option<PathBuf>,
    #[arg(long, value_enum, default_value_t = orchestrator::runner::RunMode::Realtime)]
    pub mode: orchestrator::runner::RunMode,
    #[command(flatten)]
    pub process: ProcessArgs,
    #[command(flatten)]
    pub limits: LimitArgs,
    /// Answer every measurement with a zero input (runtime overhead only).
    #[arg(long)]
    pub null_controller: bool,
    /// Run the agent processes with this binary instead of the project's `agent`: a program
    /// of yours that calls `agent::process::agent_main` with your own controller factory.
    #[arg(long, value_name = "PATH")]
    pub agent_binary: Option<PathBuf>,
    /// Skip latency.png, trajectories.png and errors.png.
    #[arg(long)]
    pub no_plots: bool,
    /// No summary on the terminal.
    #[arg(long, short)]
    pub quiet: bool,
}

#[derive(clap::Args, Debug)]
pub struct BenchArgs {
    /// Scenario TOML file; default: the paper's case (iii), embedded.
    #[arg(conflicts_with = "agents")]
    pub scenario: Option<PathBuf>,
    /// Benchmark a generated lattice swarm of this many agents instead of a scenario.
    #[arg(long, value_parser = clap::value_parser!(u32).range(3..=1024))]
    pub agents: Option<u32>,
    /// Seconds of each variant's run.
    #[arg(long, default_value_t = 20.0)]
    pub duration_s: f64,
    /// Tick rate.
    #[arg(long, default_value_t = 1000.0)]
    pub rate_hz: f64,
    /// Variants to run, in order.
    #[arg(long, value_enum, value_delimiter = ',', default_values_t = [orchestrator::runner::bench::Variant::Null, orchestrator::runner::bench::Variant::Projection, orchestrator::runner::bench::Variant::Clarabel])]
    pub variants: Vec<orchestrator::runner::bench::Variant>,
    /// Before the variants, run Debian's `cyclictest` (rt-tests) on the run's cores at the
    /// tick interval and the loop's priority for as long as one variant, and report its figures
    /// beside the runs' own floor probe.
    #[arg(long)]
    pub cyclictest: bool,
    /// Run each variant with this many agents remote (the last in scenario order), e.g.
    /// `0,2,4,8`: each served by an `orchestrator agents` process on this machine over Zenoh,
    /// through `--link-shape` when given.
    #[arg(long, value_delimiter = ',')]
    pub remote_counts: Option<Vec<usize>>,
    #[command(flatten)]
    pub process: ProcessArgs,
    /// Output folder (one sub-folder per variant, plus bench.json and bench.md); default:
    /// out/bench-<swarm>.
    #[arg(long)]
    pub out: Option<PathBuf>,
}

#[derive(clap::Args, Debug)]
pub struct ReplayArgs {
    /// A run folder with recording.mcap (or the file itself).
    pub run: PathBuf,
    /// Only this agent's commands.
    #[arg(long)]
    pub agent: Option<u32>,
    /// Compare from this mission time (s); earlier steps still run, for the controllers' state.
    #[arg(long)]
    pub from: Option<f64>,
    /// Compare up to this mission time (s).
    #[arg(long)]
    pub to: Option<f64>,
    /// Also re-integrate the dynamics from the recorded inputs and compare states and sensing.
    #[arg(long)]
    pub world: bool,
    /// Replay against this scenario (the same agents, other parameters) instead of the recorded
    /// one: where a changed controller first answers differently.
    #[arg(long)]
    pub scenario: Option<PathBuf>,
}

#[derive(clap::Args, Debug)]
pub struct GenerateArgs {
    /// Agents in all, leaders included.
    #[arg(long, value_parser = clap::value_parser!(u32).range(3..=10_000))]
    pub agents: u32,
    #[arg(long, default_value_t = 2)]
    pub leaders: u32,
    /// The same seed gives the same scenario.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Seconds a run lasts by default (the leaders' circle is endless).
    #[arg(long, default_value_t = 3600.0)]
    pub duration_s: f64,
    #[arg(long, value_parser = ["clarabel", "projection"], default_value = "projection")]
    pub solver: String,
    /// 2: a planar swarm of mixed dynamics; 3: double integrators in space.
    #[arg(long, default_value = "2", value_parser = parse_dimension)]
    pub dimension: swarm_model::Dimension,
    /// Collision avoidance on: a `[safety]` table (robots of radius 0.15 m, braking at 1 m/s^2).
    #[arg(long)]
    pub safety: bool,
    /// Obstacles where the followers fly during the run (discs and boxes in the plane, spheres
    /// and vertical cylinders in space), clear of every start and of the leaders' paths; turns
    /// `--safety` on.
    #[arg(long, default_value_t = 0)]
    pub obstacles: usize,
    /// Where to write the scenario.
    #[arg(long)]
    pub out: PathBuf,
}

/// The pass/fail limits of `run` and `soak`: a run that breaks one exits non-zero.
#[derive(clap::Args, Debug)]
pub struct LimitArgs {
    /// Fail above this many deadline misses.
    #[arg(long)]
    pub max_deadline_misses: Option<u64>,
    /// Fail above this many misses charged to the runtime itself (not to the platform's
    /// stalls, the controller or a dead agent; see misses.csv).
    #[arg(long)]
    pub max_runtime_misses: Option<u64>,
    /// Fail when a restarted agent process took longer than this (ms) from its failure to its
    /// first accepted command, or never answered again.
    #[arg(long)]
    pub max_rejoin_ms: Option<f64>,
    /// Fail when the formation's rigidity is lost at any time.
    #[arg(long)]
    pub require_rigid: bool,
    /// Fail when two robots, or a robot and an obstacle, came within the scenario's
    /// `[safety]` radius on any tick (the scenario must have `[safety]`).
    #[arg(long)]
    pub require_safe: bool,
    /// Fail a real-time run in which physics itself woke a period or more late, and so
    /// coasted (served no agent), on more than this percentage of its ticks: such a run did
    /// not run at its rate. 100 keeps a run on a loaded machine for its other checks.
    #[arg(long, default_value_t = orchestrator::contract::soak::DEFAULT_MAX_COASTED_PCT)]
    pub max_coasted_pct: f64,
}

#[derive(clap::Args, Debug)]
pub struct SoakArgs {
    /// Scenario TOML file (its leaders' path should repeat: circle or repeating waypoints);
    /// default: the paper's case (iii), embedded.
    pub scenario: Option<PathBuf>,
    /// How long: seconds, or 90s, 10m, 1h, 1h30m.
    #[arg(long)]
    pub duration: String,
    /// Output folder; default: out/<scenario name>-soak.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Seconds between status lines and memory samples.
    #[arg(long, default_value_t = 10.0)]
    pub status_every_s: f64,
    #[command(flatten)]
    pub process: ProcessArgs,
    #[command(flatten)]
    pub limits: LimitArgs,
    /// Fail when any process's resident memory grows by more than this, from the first
    /// sample (after start-up) to the last.
    #[arg(long)]
    pub max_rss_growth_pct: Option<f64>,
    /// Inject faults: `kill-every=10s[,hang-every=60s][,seed=S]` SIGKILLs a random agent
    /// process every 10 s (and SIGSTOPs one every 60 s); the seed makes it repeatable.
    #[arg(long)]
    pub chaos: Option<String>,
    /// Skip latency.png, trajectories.png and errors.png.
    #[arg(long)]
    pub no_plots: bool,
    /// No status lines.
    #[arg(long, short)]
    pub quiet: bool,
}

/// `--agents-per-process`: a count, or the automatic grouping.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum AgentsPerProcess {
    Auto,
    Count(u32),
}

/// `auto` or a count of at least 1.
fn parse_agents_per_process(text: &str) -> Result<AgentsPerProcess, String> {
    if text == "auto" {
        return Ok(AgentsPerProcess::Auto);
    }
    match text.parse::<u32>() {
        Ok(n) if n >= 1 => Ok(AgentsPerProcess::Count(n)),
        _ => Err(format!(
            "`{text}` is neither `auto` nor a whole number of agents of at least 1"
        )),
    }
}

fn parse_actuation(s: &str) -> Result<Actuation, String> {
    [Actuation::AtSample, Actuation::NextTick]
        .into_iter()
        .find(|a| a.name() == s)
        .ok_or_else(|| format!("`{s}` is not an actuation: use `at-sample` or `next-tick`"))
}

fn parse_dimension(text: &str) -> Result<swarm_model::Dimension, String> {
    let n: u32 = text.parse().map_err(|_| format!("{text} is not 2 or 3"))?;
    swarm_model::Dimension::try_from(n).map_err(|e| e.to_string())
}
