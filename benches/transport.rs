//! Transport baseline: the runtime's fan-out loop with no physics and no controller, once over
//! iceoryx2 (the runtime's own services and agent process with the null controller) and once over
//! Unix domain datagram sockets carrying the same bytes between the same processes. Each tick:
//! at the absolute release, send every agent its measurement, then wait until every command is
//! back or the deadline passes. Same pinning (hub on core 0, agents alternating cores), same
//! clock, same histograms, so the difference is the transport.
//!
//! ```sh
//! cargo bench -p benchmarks --bench transport -- --agents 8 --seconds 20
//! ```
//! The binary re-runs itself as the agent processes (`--role ...`).

use agent::server::AgentServer;
use hdrhistogram::Histogram;
use physics::ports::PhysicsPorts;
use std::os::unix::net::UnixDatagram;
use std::path::{Path, PathBuf};
use std::process::{Child, Command as Process};
use std::time::Duration;
use swarm_model::messages::{Command, Measurement};
use swarm_model::Scenario;
use swarm_runtime::clock::{now_ns, sleep_until_ns};
use swarm_runtime::ipc::{self, RunServices, RunShape};
use swarm_runtime::realtime::{self, RealtimeRequest};

const DEADLINE_NS: u64 = 500_000;
const PERIOD_NS: u64 = 1_000_000;

struct Options {
    agents: usize,
    seconds: f64,
}

fn arg(args: &[String], name: &str) -> Option<String> {
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1).cloned())
}

fn pin(process: &str, core: usize) {
    let report = realtime::apply(
        process,
        &RealtimeRequest {
            core: Some(core),
            tight_timer_slack: true,
            ..RealtimeRequest::default()
        },
    );
    for f in report.failures() {
        eprintln!("{process}: {} not applied: {}", f.setting, f.detail);
    }
}

fn cores() -> usize {
    core_affinity::get_core_ids().map_or(1, |c| c.len()).max(1)
}

fn scenario(agents: usize) -> Scenario {
    let text = orchestrator::swarms::lattice_toml(agents.max(16), 1.0, "projection");
    Scenario::from_toml(&text, "transport bench").expect("lattice is valid")
}

/// What one transport's loop measured.
struct Figures {
    tick: Histogram<u64>,
    control_loop: Histogram<u64>,
    misses: u64,
    ticks: u64,
}

impl Figures {
    fn new() -> Self {
        let h = || Histogram::new_with_bounds(1, 60_000_000_000, 3).unwrap();
        Figures {
            tick: h(),
            control_loop: h(),
            misses: 0,
            ticks: 0,
        }
    }
}

fn spawn_agents(role: &str, agents: usize, extra: &[String]) -> Vec<Child> {
    let exe = std::env::current_exe().expect("own path");
    (0..agents)
        .map(|k| {
            Process::new(&exe)
                .args([
                    "--role",
                    role,
                    "--index",
                    &k.to_string(),
                    "--agents",
                    &agents.to_string(),
                ])
                .args(extra)
                .spawn()
                .expect("spawn agent")
        })
        .collect()
}

fn stop(children: Vec<Child>) {
    for mut c in children {
        // SAFETY: kill(2) on our own, unreaped child.
        unsafe { libc::kill(c.id() as i32, libc::SIGTERM) };
        let _ = c.wait();
    }
}

// ---------- iceoryx2 ----------

fn iceoryx2_hub(o: &Options) -> Figures {
    let n = o.agents;
    let run_id = format!("transport{}", std::process::id());
    let _domain = swarm_runtime::ipc::domain::RunDomain::claim(&run_id).unwrap();
    let services = RunServices::new(
        &run_id,
        RunShape {
            agents: n,
            processes: n,
        },
    )
    .unwrap();
    let s = scenario(n);
    let ids: Vec<u32> = s.ids()[..n].to_vec();
    // One agent per process: each process's batch holds one measurement.
    let processes: Vec<_> = (0..n).map(|a| a..a + 1).collect();
    let ports = PhysicsPorts::create(&services, &processes).unwrap();
    let children = spawn_agents("iceoryx2", n, &["--run-id".into(), run_id]);
    ports
        .wait_for_agents(
            &ids,
            &(0..n).collect::<Vec<_>>(),
            Duration::from_secs(20),
            || false,
        )
        .expect("agents connect");
    pin("hub", 0);
    let mut f = Figures::new();
    let mut got = vec![false; n];
    let ticks = (o.seconds * 1e9 / PERIOD_NS as f64) as u64;
    let start = now_ns() + PERIOD_NS;
    for k in 0..ticks {
        let release = start + k * PERIOD_NS;
        sleep_until_ns(release);
        for (a, &id) in ids.iter().enumerate() {
            let mut sample = ports.measurements[a].loan_slice(1).unwrap();
            let m = &mut sample.payload_mut()[0].0;
            m.agent_id = id;
            m.tick = k;
            m.published_ns = now_ns();
            sample.send().unwrap();
            ports.wake[a].notify().unwrap();
        }
        got.fill(false);
        let mut pending = n;
        let deadline = release + DEADLINE_NS;
        loop {
            for (a, seen) in got.iter_mut().enumerate() {
                while let Ok(Some(batch)) = ports.commands[a].receive() {
                    let c = &batch.payload()[0];
                    if c.tick == k && !*seen {
                        *seen = true;
                        pending -= 1;
                        f.control_loop
                            .saturating_record(now_ns() - c.measurement_published_ns);
                    }
                }
            }
            let now = now_ns();
            if pending == 0 || now >= deadline {
                f.tick.saturating_record(now - release);
                break;
            }
            let Some(timeout) = ipc::listener_timeout(deadline - now) else {
                f.tick.saturating_record(now - release);
                break;
            };
            let _ = ipc::wait_for_notifications(&ports.commands_ready, timeout, |_| {});
        }
        f.misses += pending as u64;
        f.ticks += 1;
    }
    stop(children);
    f
}

fn iceoryx2_agent(index: usize, agents: usize, run_id: &str) {
    swarm_runtime::signals::install_stop_handler();
    let s = scenario(agents);
    let services = RunServices::new(
        run_id,
        RunShape {
            agents,
            processes: agents,
        },
    )
    .unwrap();
    let mut server = AgentServer::connect(
        &s,
        &services,
        index,
        index..index + 1,
        &agent::factory::NullControllers,
        Duration::from_secs(20),
    )
    .expect("connect");
    pin(&format!("agent-{index}"), (index + 1) % cores());
    while !swarm_runtime::signals::stop_requested() {
        server.serve_once(Duration::from_millis(100));
    }
}

// ---------- Unix domain datagram sockets ----------

fn as_bytes<T: Copy>(v: &T) -> &[u8] {
    // SAFETY: `T` is one of the wire messages: `repr(C)`, `Copy`, no pointers; every byte is
    // readable (padding included, which the receiver never interprets).
    unsafe { std::slice::from_raw_parts((v as *const T).cast::<u8>(), std::mem::size_of::<T>()) }
}

fn from_bytes<T: Copy + Default>(bytes: &[u8]) -> Option<T> {
    (bytes.len() == std::mem::size_of::<T>()).then(|| {
        let mut v = T::default();
        // SAFETY: same size, plain data written by a process of this build from a valid value.
        unsafe {
            std::ptr::copy_nonoverlapping(
                bytes.as_ptr(),
                (&mut v as *mut T).cast::<u8>(),
                bytes.len(),
            )
        };
        v
    })
}

/// Waits up to `timeout_ns` for `socket` to be readable.
fn wait_readable(socket: &UnixDatagram, timeout_ns: u64) -> bool {
    use std::os::fd::AsRawFd;
    let mut fd = libc::pollfd {
        fd: socket.as_raw_fd(),
        events: libc::POLLIN,
        revents: 0,
    };
    let ts = libc::timespec {
        tv_sec: (timeout_ns / 1_000_000_000) as libc::time_t,
        tv_nsec: (timeout_ns % 1_000_000_000) as libc::c_long,
    };
    // SAFETY: one valid pollfd and a valid timespec; no signal mask change.
    unsafe { libc::ppoll(&mut fd, 1, &ts, std::ptr::null()) > 0 }
}

fn socket_dir(hub_pid: u32) -> PathBuf {
    std::env::temp_dir().join(format!("swarm-uds-{hub_pid}"))
}

fn uds_hub(o: &Options) -> Figures {
    let n = o.agents;
    let dir = socket_dir(std::process::id());
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let hub = UnixDatagram::bind(dir.join("hub")).unwrap();
    hub.set_nonblocking(true).unwrap();
    // Sends never block the loop: a full agent queue drops the measurement (counted as the
    // agent's miss), as iceoryx2's safe overflow would overwrite it.
    let sender = UnixDatagram::unbound().unwrap();
    sender.set_nonblocking(true).unwrap();
    let children = spawn_agents("uds", n, &["--dir".into(), dir.display().to_string()]);
    let agent_path = |a: usize| dir.join(format!("agent-{a}"));
    while !(0..n).all(|a| agent_path(a).exists()) {
        std::thread::sleep(Duration::from_millis(5));
    }
    pin("hub", 0);
    let mut f = Figures::new();
    let mut got = vec![false; n];
    let mut buf = vec![0u8; 4096];
    let mut m = Measurement::default();
    let ticks = (o.seconds * 1e9 / PERIOD_NS as f64) as u64;
    let start = now_ns() + PERIOD_NS;
    for k in 0..ticks {
        let release = start + k * PERIOD_NS;
        sleep_until_ns(release);
        for a in 0..n {
            m.agent_id = a as u32;
            m.tick = k;
            m.published_ns = now_ns();
            let _ = sender.send_to(as_bytes(&m), agent_path(a));
        }
        got.fill(false);
        let mut pending = n;
        let deadline = release + DEADLINE_NS;
        loop {
            let now = now_ns();
            if pending == 0 || now >= deadline {
                f.tick.saturating_record(now - release);
                break;
            }
            // ppoll has nanosecond resolution; SO_RCVTIMEO would round up to a scheduler tick.
            if !wait_readable(&hub, deadline - now) {
                continue;
            }
            let Ok(len) = hub.recv(&mut buf) else {
                continue;
            };
            if let Some(c) = from_bytes::<Command>(&buf[..len]) {
                let a = c.agent_id as usize;
                if c.tick == k && a < n && !got[a] {
                    got[a] = true;
                    pending -= 1;
                    f.control_loop
                        .saturating_record(now_ns() - c.measurement_published_ns);
                }
            }
        }
        f.misses += pending as u64;
        f.ticks += 1;
    }
    stop(children);
    let _ = std::fs::remove_dir_all(&dir);
    f
}

fn uds_agent(index: usize, dir: &Path) {
    swarm_runtime::signals::install_stop_handler();
    let path = dir.join(format!("agent-{index}"));
    let tmp = dir.join(format!(".agent-{index}"));
    let socket = UnixDatagram::bind(&tmp).unwrap();
    std::fs::rename(&tmp, &path).unwrap();
    socket
        .set_read_timeout(Some(Duration::from_millis(100)))
        .unwrap();
    pin(&format!("agent-{index}"), (index + 1) % cores());
    let hub = dir.join("hub");
    let sender = UnixDatagram::unbound().unwrap();
    sender.set_nonblocking(true).unwrap();
    let mut buf = vec![0u8; 4096];
    while !swarm_runtime::signals::stop_requested() {
        let Ok(len) = socket.recv(&mut buf) else {
            continue;
        };
        let woke = now_ns();
        let Some(m) = from_bytes::<Measurement>(&buf[..len]) else {
            continue;
        };
        let c = Command {
            agent_id: m.agent_id,
            tick: m.tick,
            measurement_published_ns: m.published_ns,
            woke_ns: woke,
            sent_ns: now_ns(),
            ..Command::default()
        };
        let _ = sender.send_to(as_bytes(&c), &hub);
    }
}

// ---------- report ----------

fn row(name: &str, f: &Figures) -> String {
    let us = |h: &Histogram<u64>, p: f64| h.value_at_percentile(p) as f64 / 1000.0;
    format!(
        "| {name} | {} | {} | {:.0} | {:.0} | {:.0} | {:.0} | {:.0} | {:.0} | {:.0} |",
        f.ticks,
        f.misses,
        us(&f.tick, 50.0),
        us(&f.tick, 99.0),
        us(&f.tick, 99.9),
        f.tick.max() as f64 / 1000.0,
        us(&f.control_loop, 50.0),
        us(&f.control_loop, 99.0),
        f.control_loop.max() as f64 / 1000.0
    )
}

fn main() {
    ipc::quiet_logging();
    let args: Vec<String> = std::env::args().collect();
    let agents: usize = arg(&args, "--agents")
        .and_then(|v| v.parse().ok())
        .unwrap_or(8);
    if let Some(role) = arg(&args, "--role") {
        let index: usize = arg(&args, "--index")
            .and_then(|v| v.parse().ok())
            .expect("--index");
        match role.as_str() {
            "iceoryx2" => iceoryx2_agent(index, agents, &arg(&args, "--run-id").expect("--run-id")),
            "uds" => uds_agent(index, Path::new(&arg(&args, "--dir").expect("--dir"))),
            other => panic!("unknown role {other}"),
        }
        return;
    }
    let seconds: f64 = arg(&args, "--seconds")
        .and_then(|v| v.parse().ok())
        .unwrap_or(10.0);
    let o = Options { agents, seconds };
    let machine = orchestrator::runner::bench::Machine::read();
    println!(
        "transport baseline: {agents} agent processes, 1 kHz, deadline 500 us, {seconds} s each; {} ({} cores), Linux {}",
        machine.cpu, machine.cores, machine.kernel
    );
    println!("| transport | ticks | misses | tick p50 | tick p99 | tick p99.9 | tick max | loop p50 | loop p99 | loop max |");
    println!("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
    println!(
        "{}",
        row("iceoryx2 (shared memory + events)", &iceoryx2_hub(&o))
    );
    println!("{}", row("Unix datagram sockets", &uds_hub(&o)));
    println!("latencies in us; tick = release -> all commands in; loop = measurement sent -> command received");
}
