//! Helpers shared by the integration tests.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::{Mutex, MutexGuard};
use std::time::{Duration, Instant};
use swarm_model::Scenario;

/// Loads a shipped scenario by file name (`paper-case-iii.toml`).
pub fn shipped(name: &str) -> Scenario {
    swarm_runtime::files::read_scenario(&shipped_path(name)).unwrap_or_else(|e| panic!("{e}"))
}

pub fn shipped_path(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../scenarios")
        .join(name)
}

/// The folder with the workspace's binaries: the test executable lives in `<profile>/deps`.
pub fn bin_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("test executable path");
    let dir = exe
        .parent()
        .and_then(Path::parent)
        .expect("<profile>/deps/<test>")
        .to_path_buf();
    for name in ["orchestrator", "physics", "agent", "gateway"] {
        assert!(
            dir.join(name).is_file(),
            "{} is missing: run the tests with `cargo test --workspace --release`",
            dir.join(name).display()
        );
    }
    dir
}

/// The orchestrator binary, with the sibling binaries found next to it.
pub fn orchestrator() -> Command {
    let mut cmd = Command::new(bin_dir().join("orchestrator"));
    cmd.env_remove("SWARM_BIN_DIR");
    cmd
}

/// A fresh, empty folder under the target folder.
pub fn scratch(name: &str) -> PathBuf {
    let dir = bin_dir().join("test-scratch").join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// The scenario text of `name` with `[simulation] duration` set to `seconds`.
pub fn with_duration(name: &str, seconds: f64) -> String {
    let text = std::fs::read_to_string(shipped_path(name)).unwrap();
    let mut table: toml::Table = text.parse().unwrap();
    table["simulation"]
        .as_table_mut()
        .expect("[simulation]")
        .insert("duration".into(), toml::Value::Float(seconds));
    toml::to_string(&table).unwrap()
}

/// Every iceoryx2 file on this host except its global management file, which persists by
/// design and belongs to no run.
pub fn iceoryx2_files() -> BTreeSet<PathBuf> {
    let mut files = BTreeSet::new();
    if let Ok(entries) = std::fs::read_dir("/dev/shm") {
        for e in entries.flatten() {
            let name = e.file_name().to_string_lossy().to_string();
            if name.starts_with("iox2_") && !name.ends_with(".global_mgmt") {
                files.insert(e.path());
            }
        }
    }
    let mut stack = vec![PathBuf::from("/tmp/iceoryx2")];
    while let Some(dir) = stack.pop() {
        let Ok(entries) = std::fs::read_dir(&dir) else {
            continue;
        };
        for e in entries.flatten() {
            let path = e.path();
            if path.is_dir() {
                stack.push(path);
            } else if !path.to_string_lossy().ends_with(".global_mgmt") {
                files.insert(path);
            }
        }
    }
    files
}

static SERIAL: Mutex<()> = Mutex::new(());

/// Runs that watch the host's iceoryx2 files hold this, so no other test's run shows up.
pub fn serial() -> MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(|e| e.into_inner())
}

/// A test that runs the real binaries and watches the host's iceoryx2 files: it holds the
/// [`serial`] lock, remembers the files there before and has a fresh folder.
pub struct Isolated {
    _guard: MutexGuard<'static, ()>,
    before: BTreeSet<PathBuf>,
    pub dir: PathBuf,
}

impl Isolated {
    pub fn new(name: &str) -> Isolated {
        let guard = serial();
        Isolated {
            before: iceoryx2_files(),
            dir: scratch(name),
            _guard: guard,
        }
    }

    /// Fails the test if a file of its runs stayed behind.
    pub fn assert_no_files_left(&self) {
        assert_eq!(
            iceoryx2_files(),
            self.before,
            "iceoryx2 files of the run stayed behind"
        );
    }
}

/// Reads a JSON file.
pub fn json(path: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
    serde_json::from_str(&text).unwrap()
}

/// `run <scenario> --out <out>` then `extra`: the argument vector of every runtime test's run.
pub fn run_args(scenario: &Path, out: &Path, extra: &[&str]) -> Vec<std::ffi::OsString> {
    let mut args: Vec<std::ffi::OsString> =
        vec!["run".into(), scenario.into(), "--out".into(), out.into()];
    args.extend(extra.iter().map(Into::into));
    args
}

/// Case (iii) cut to `seconds`, written into `dir`; its path.
pub fn case_iii(dir: &Path, seconds: f64) -> PathBuf {
    let scenario = dir.join("case-iii.toml");
    std::fs::write(&scenario, with_duration("paper-case-iii.toml", seconds)).unwrap();
    scenario
}

/// `orchestrator run` of `scenario` into `out` (quiet, no plots, then `extra`), its output
/// piped, once physics has started ticking.
pub fn start_run(scenario: &Path, out: &Path, extra: &[&str]) -> std::process::Child {
    let child = orchestrator()
        .args(run_args(scenario, out, &[QUIET.as_slice(), extra].concat()))
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    wait_for("the run to start", Duration::from_secs(20), || {
        out.join(".run/physics-started").exists()
    });
    child
}

/// Sends `sig` to `pid`.
pub fn signal(pid: u32, sig: i32) {
    // SAFETY: kill(2) with a pid a test started or read from /proc.
    unsafe { libc::kill(pid as i32, sig) };
}

/// Flags of a run whose terminal output and plots a test does not look at.
pub const QUIET: [&str; 2] = ["--quiet", "--no-plots"];
/// For a real-time run whose test is about what the run does, not its pace: ticks physics
/// coasted through a stall of the machine do not fail it (`ending.rs` tests that rule itself).
pub const ANY_PACE: [&str; 2] = ["--max-coasted-pct", "100"];
/// [`QUIET`] in lockstep.
pub const QUIET_LOCKSTEP: [&str; 4] = ["--mode", "lockstep", "--quiet", "--no-plots"];

/// `orchestrator run` (see [`run_args`]) to its end.
pub fn run_swarm(scenario: &Path, out: &Path, extra: &[&str]) -> std::process::Output {
    orchestrator()
        .args(run_args(scenario, out, extra))
        .output()
        .expect("start the orchestrator")
}

/// Runs the orchestrator with `args` to its end.
pub fn run(args: &[&str]) -> std::process::Output {
    orchestrator()
        .args(args)
        .output()
        .expect("start the orchestrator")
}

pub fn stderr(o: &std::process::Output) -> String {
    String::from_utf8_lossy(&o.stderr).to_string()
}

/// The pid of the orchestrator's child whose command line holds `needle`.
pub fn child_with(parent: u32, needle: &str) -> Option<u32> {
    for e in std::fs::read_dir("/proc").ok()?.flatten() {
        let Ok(pid) = e.file_name().to_string_lossy().parse::<u32>() else {
            continue;
        };
        let Ok(stat) = std::fs::read_to_string(format!("/proc/{pid}/stat")) else {
            continue;
        };
        // ppid is the second field after the parenthesised command name.
        let after = &stat[stat.rfind(')').map_or(0, |i| i + 2)..];
        let ppid: u32 = after
            .split_whitespace()
            .nth(1)
            .and_then(|p| p.parse().ok())
            .unwrap_or(0);
        if ppid != parent {
            continue;
        }
        let cmdline = std::fs::read(format!("/proc/{pid}/cmdline")).unwrap_or_default();
        let cmdline = String::from_utf8_lossy(&cmdline).replace('\0', " ");
        if cmdline.contains(needle) {
            return Some(pid);
        }
    }
    None
}

pub fn wait_for(what: &str, timeout: Duration, mut done: impl FnMut() -> bool) {
    let start = Instant::now();
    while !done() {
        assert!(start.elapsed() < timeout, "timed out waiting for {what}");
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// A free TCP port on loopback (bound and released: the router takes it a moment later).
pub fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// Case (iii) at 100 Hz for `seconds`.
pub fn case_iii_100hz(dir: &std::path::Path, seconds: f64) -> std::path::PathBuf {
    let text = with_duration("paper-case-iii.toml", seconds);
    let mut table: toml::Table = text.parse().unwrap();
    table["simulation"]
        .as_table_mut()
        .unwrap()
        .insert("dt".into(), toml::Value::Float(0.01));
    let path = dir.join("case-iii-100hz.toml");
    std::fs::write(&path, toml::to_string(&table).unwrap()).unwrap();
    path
}

/// The credentials file the run at `out` writes for remote agent process `process`, once it is
/// there.
pub fn credentials(out: &std::path::Path, process: usize) -> std::path::PathBuf {
    let file = out.join(format!("link-keys/remote-{process}.toml"));
    wait_for("the run's link keys", Duration::from_secs(30), || {
        file.exists()
    });
    file
}
