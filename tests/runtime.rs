//! The multi-process runtime end to end: the real `orchestrator`, `physics` and `agent`
//! binaries over iceoryx2. No latency thresholds (these machines are noisy): counts, files
//! and results only.

use integration_tests::{
    iceoryx2_files, json, orchestrator, scratch, serial, shipped_path, with_duration,
};
use std::path::Path;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

fn run(args: &[&str]) -> Output {
    orchestrator()
        .args(args)
        .output()
        .expect("start the orchestrator")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).to_string()
}

/// `sim` and `run --mode lockstep` of `scenario` into `dir/sim` and `dir/run`.
fn sim_and_lockstep(scenario: &Path, dir: &Path) -> (Output, Output) {
    let sim = dir.join("sim");
    let lock = dir.join("run");
    let s = run(&[
        "sim",
        scenario.to_str().unwrap(),
        "--out",
        sim.to_str().unwrap(),
        "--quiet",
        "--no-plots",
    ]);
    let r = run(&[
        "run",
        scenario.to_str().unwrap(),
        "--mode",
        "lockstep",
        "--out",
        lock.to_str().unwrap(),
        "--quiet",
        "--no-plots",
    ]);
    (s, r)
}

/// The report without what legitimately differs between `sim` and `run`.
fn comparable(report: &Path) -> serde_json::Value {
    let mut v = json(report);
    let o = v.as_object_mut().unwrap();
    for k in ["run", "wall_time_s", "runtime"] {
        o.remove(k);
    }
    v
}

fn assert_lockstep_equals_sim(name: &str) {
    let _guard = serial();
    let before = iceoryx2_files();
    let dir = scratch(&format!("lockstep-{name}"));
    let (s, r) = sim_and_lockstep(&shipped_path(name), &dir);
    assert!(s.status.success(), "{}", stderr(&s));
    assert!(r.status.success(), "{}", stderr(&r));
    let sim_csv = std::fs::read(dir.join("sim/timeseries.csv")).unwrap();
    let run_csv = std::fs::read(dir.join("run/timeseries.csv")).unwrap();
    assert!(sim_csv.len() > 1000);
    assert!(
        sim_csv == run_csv,
        "{name}: timeseries.csv differs between sim and lockstep"
    );
    assert_eq!(
        comparable(&dir.join("sim/report.json")),
        comparable(&dir.join("run/report.json"))
    );
    let report = json(&dir.join("run/report.json"));
    let rt = &report["runtime"];
    assert_eq!(rt["deadline_misses"], 0);
    assert_eq!(rt["ticks"], rt["ticks_planned"]);
    assert_eq!(rt["processes"]["agent_processes"], 8);
    assert_eq!(iceoryx2_files(), before, "files of the run stayed behind");
}

#[test]
fn lockstep_over_processes_reproduces_sim_case_i() {
    assert_lockstep_equals_sim("paper-case-i.toml");
}

#[test]
fn lockstep_over_processes_reproduces_sim_case_ii() {
    assert_lockstep_equals_sim("paper-case-ii.toml");
}

#[test]
fn lockstep_over_processes_reproduces_sim_case_iii() {
    assert_lockstep_equals_sim("paper-case-iii.toml");
}

#[test]
fn grouped_agents_in_lockstep_reproduce_sim() {
    let _guard = serial();
    let dir = scratch("grouped");
    let scenario = dir.join("case-iii-5s.toml");
    std::fs::write(&scenario, with_duration("paper-case-iii.toml", 5.0)).unwrap();
    let sim = dir.join("sim");
    let s = run(&[
        "sim",
        scenario.to_str().unwrap(),
        "--out",
        sim.to_str().unwrap(),
        "--quiet",
        "--no-plots",
    ]);
    assert!(s.status.success(), "{}", stderr(&s));
    let out = dir.join("run");
    let r = run(&[
        "run",
        scenario.to_str().unwrap(),
        "--mode",
        "lockstep",
        "--agents-per-process",
        "3",
        "--out",
        out.to_str().unwrap(),
        "--quiet",
        "--no-plots",
    ]);
    assert!(r.status.success(), "{}", stderr(&r));
    assert_eq!(
        std::fs::read(sim.join("timeseries.csv")).unwrap(),
        std::fs::read(out.join("timeseries.csv")).unwrap()
    );
    assert_eq!(
        json(&out.join("report.json"))["runtime"]["processes"]["agent_processes"],
        3
    );
}

#[test]
fn realtime_run_keeps_rigidity_and_writes_consistent_outputs() {
    let _guard = serial();
    let before = iceoryx2_files();
    let dir = scratch("realtime");
    let scenario = dir.join("case-iii-3s.toml");
    std::fs::write(&scenario, with_duration("paper-case-iii.toml", 3.0)).unwrap();
    let out = dir.join("out");
    let r = run(&[
        "run",
        scenario.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(r.status.success(), "{}", stderr(&r));
    let text = String::from_utf8_lossy(&r.stdout);
    assert!(
        text.contains("control_loop") && text.contains("deadline misses"),
        "{text}"
    );
    for f in [
        "report.json",
        "timeseries.csv",
        "latency.json",
        "latency.png",
        "trajectories.png",
        "errors.png",
        "scenario.toml",
    ] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    assert!(!out.join(".run").exists() && !out.join("physics.json").exists());

    let report = json(&out.join("report.json"));
    let rt = &report["runtime"];
    let ticks = rt["ticks"].as_u64().unwrap();
    assert_eq!(ticks, 3000);
    assert_eq!(
        report["rigidity_lost_intervals"].as_array().unwrap().len(),
        0
    );
    assert!(report["min_log10_det_bff"].as_f64().unwrap() > -16.0);
    let latency = json(&out.join("latency.json"));
    let mut misses = 0;
    for a in rt["agents"].as_array().unwrap() {
        let id = a["id"].as_u64().unwrap().to_string();
        let accepted = a["accepted"].as_u64().unwrap();
        let missed = a["deadline_misses"].as_u64().unwrap();
        assert_eq!(
            accepted + missed,
            ticks,
            "agent {id}: every tick is accepted or missed"
        );
        assert_eq!(
            latency["agents"][&id]["control_loop"]["count"]
                .as_u64()
                .unwrap(),
            accepted
        );
        assert_eq!(
            latency["agents"][&id]["deadline_misses"].as_u64().unwrap(),
            missed
        );
        misses += missed;
    }
    assert_eq!(latency["deadline_misses"].as_u64().unwrap(), misses);
    assert_eq!(rt["deadline_misses"].as_u64().unwrap(), misses);
    let overall = &latency["overall"];
    assert_eq!(overall["tick_latency"]["count"].as_u64().unwrap(), ticks);
    assert_eq!(overall["release_jitter"]["count"].as_u64().unwrap(), ticks);
    let loop_p50 = overall["control_loop"]["p50_ns"].as_u64().unwrap();
    assert!(loop_p50 > 0 && loop_p50 <= overall["control_loop"]["max_ns"].as_u64().unwrap());

    // Every histogram has its .hgrm file, whose footer agrees with latency.json.
    let hgrm = std::fs::read_to_string(out.join("hgrm/tick_latency.hgrm")).unwrap();
    assert!(
        hgrm.starts_with("       Value     Percentile TotalCount 1/(1-Percentile)"),
        "{hgrm}"
    );
    assert!(
        hgrm.contains(&format!("Total count    = {ticks:>12}]")),
        "{hgrm}"
    );
    let files = std::fs::read_dir(out.join("hgrm")).unwrap().count();
    assert_eq!(files, 5 + 3 * 8);
    let rows = std::fs::read_to_string(out.join("timeseries.csv"))
        .unwrap()
        .lines()
        .count();
    assert_eq!(
        rows,
        1 + 300 + 1,
        "header, a row every 10 ms, the final state"
    );
    let phys = &rt["realtime"]["physics"]["settings"];
    assert!(phys
        .as_array()
        .unwrap()
        .iter()
        .any(|s| s["setting"] == "cpu_pinning"));
    assert_eq!(
        rt["realtime"]["agent_processes"].as_array().unwrap().len(),
        8
    );
    assert_eq!(iceoryx2_files(), before, "files of the run stayed behind");
}

#[test]
fn two_concurrent_runs_do_not_see_each_other() {
    let _guard = serial();
    let before = iceoryx2_files();
    let dir = scratch("concurrent");
    let a = dir.join("a.toml");
    let b = dir.join("b.toml");
    std::fs::write(&a, with_duration("paper-case-i.toml", 4.0)).unwrap();
    std::fs::write(&b, with_duration("paper-case-iii.toml", 4.0)).unwrap();
    let start = |scenario: &Path, out: &str| {
        orchestrator()
            .args([
                "run",
                scenario.to_str().unwrap(),
                "--mode",
                "lockstep",
                "--quiet",
                "--no-plots",
                "--out",
            ])
            .arg(dir.join(out))
            .stderr(Stdio::piped())
            .spawn()
            .unwrap()
    };
    let ra = start(&a, "run-a");
    let rb = start(&b, "run-b");
    let (oa, ob) = (
        ra.wait_with_output().unwrap(),
        rb.wait_with_output().unwrap(),
    );
    assert!(oa.status.success(), "{}", stderr(&oa));
    assert!(ob.status.success(), "{}", stderr(&ob));
    for (scenario, run_dir, sim_dir) in [(&a, "run-a", "sim-a"), (&b, "run-b", "sim-b")] {
        let sim = dir.join(sim_dir);
        let s = run(&[
            "sim",
            scenario.to_str().unwrap(),
            "--out",
            sim.to_str().unwrap(),
            "--quiet",
            "--no-plots",
        ]);
        assert!(s.status.success());
        assert!(
            std::fs::read(sim.join("timeseries.csv")).unwrap()
                == std::fs::read(dir.join(run_dir).join("timeseries.csv")).unwrap(),
            "{run_dir} differs from its own simulation"
        );
    }
    assert_eq!(iceoryx2_files(), before);
}

/// The pid of the orchestrator's child whose command line holds `needle`.
fn child_with(parent: u32, needle: &str) -> Option<u32> {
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

fn wait_for(what: &str, timeout: Duration, mut done: impl FnMut() -> bool) {
    let start = Instant::now();
    while !done() {
        assert!(start.elapsed() < timeout, "timed out waiting for {what}");
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn a_dead_agent_is_detected_reported_and_survived() {
    let _guard = serial();
    let before = iceoryx2_files();
    let dir = scratch("agent-death");
    let scenario = dir.join("case-iii-4s.toml");
    std::fs::write(&scenario, with_duration("paper-case-iii.toml", 4.0)).unwrap();
    let out = dir.join("out");
    let child = orchestrator()
        .args([
            "run",
            scenario.to_str().unwrap(),
            "--no-plots",
            "--safe-stop-after",
            "50",
            "--out",
            out.to_str().unwrap(),
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    wait_for("the run to start", Duration::from_secs(20), || {
        out.join(".run/physics-started").exists()
    });
    std::thread::sleep(Duration::from_millis(1000));
    let victim = child_with(child.id(), "--host 3 ").expect("agent process 3 (agent 4)");
    // SAFETY: kill(2) on a pid we just read; the test only sends SIGKILL.
    unsafe { libc::kill(victim as i32, libc::SIGKILL) };
    let o = child.wait_with_output().unwrap();
    assert!(
        !o.status.success(),
        "a run with a dead agent reports it in its exit code"
    );
    let err = stderr(&o);
    assert!(
        err.contains("agent process died") && err.contains("agents [4]"),
        "{err}"
    );

    let report = json(&out.join("report.json"));
    let rt = &report["runtime"];
    assert_eq!(rt["ticks"], 4000, "physics kept ticking");
    let deaths = rt["faults"]["agent_process_deaths"].as_array().unwrap();
    assert_eq!(deaths.len(), 1);
    assert_eq!(deaths[0]["agents"], serde_json::json!([4]));
    assert!(deaths[0]["status"].as_str().unwrap().contains("signal 9"));
    let events = rt["faults"]["events"].as_array().unwrap();
    let stop = events
        .iter()
        .find(|e| e["agent"] == 4 && e["kind"] == "safe-stop")
        .expect("agent 4 was brought to a safe stop");
    let t = stop["t"].as_f64().unwrap();
    assert!(t > 0.5 && t < 3.9, "safe stop at t = {t}");
    let agent4 = rt["agents"]
        .as_array()
        .unwrap()
        .iter()
        .find(|a| a["id"] == 4)
        .unwrap();
    let missed = agent4["deadline_misses"].as_u64().unwrap();
    let safe = agent4["safe_stop_ticks"].as_u64().unwrap();
    assert!(
        missed >= 1000 && safe + 50 <= missed + 1,
        "missed {missed}, safe stop {safe}"
    );
    assert_eq!(
        iceoryx2_files(),
        before,
        "the dead agent's files were not removed"
    );
}

#[test]
fn stale_files_of_a_killed_run_do_not_block_the_next_run() {
    use std::os::unix::process::CommandExt;
    let _guard = serial();
    let before = iceoryx2_files();
    let dir = scratch("stale");
    let out = dir.join("killed");
    let mut cmd: Command = orchestrator();
    cmd.args([
        "run",
        shipped_path("paper-case-iii.toml").to_str().unwrap(),
        "--quiet",
        "--no-plots",
        "--out",
        out.to_str().unwrap(),
    ])
    .stdout(Stdio::null())
    .stderr(Stdio::null())
    .process_group(0);
    let mut killed = cmd.spawn().unwrap();
    wait_for("the run to start", Duration::from_secs(20), || {
        out.join(".run/physics-started").exists()
    });
    std::thread::sleep(Duration::from_millis(300));
    // SAFETY: SIGKILL to the process group we created: the orchestrator and all its children.
    unsafe { libc::kill(-(killed.id() as i32), libc::SIGKILL) };
    killed.wait().unwrap();
    // The children are reaped by init once their parent is gone.
    wait_for(
        "the killed run's processes to vanish",
        Duration::from_secs(10),
        || child_with(1, "--run-id run").is_none() && child_with(killed.id(), "--run-id").is_none(),
    );
    let stale = iceoryx2_files();
    assert!(
        stale.len() > before.len(),
        "a killed run leaves files behind"
    );

    let scenario = dir.join("case-iii-2s.toml");
    std::fs::write(&scenario, with_duration("paper-case-iii.toml", 2.0)).unwrap();
    let next = dir.join("next");
    let r = run(&[
        "run",
        scenario.to_str().unwrap(),
        "--mode",
        "lockstep",
        "--quiet",
        "--no-plots",
        "--out",
        next.to_str().unwrap(),
    ]);
    assert!(r.status.success(), "{}", stderr(&r));
    let report = json(&next.join("report.json"));
    assert!(
        report["runtime"]["stale_iceoryx2_nodes_removed"]
            .as_u64()
            .unwrap()
            >= 1
    );
    assert_eq!(iceoryx2_files(), before, "the stale files were removed");
}

#[test]
fn startup_failures_say_what_failed() {
    let _guard = serial();
    let before = iceoryx2_files();
    let dir = scratch("startup");
    let bins = integration_tests::bin_dir();
    let fake = |name: &str, script: &str| {
        let d = dir.join(name);
        std::fs::create_dir_all(&d).unwrap();
        std::os::unix::fs::symlink(bins.join("physics"), d.join("physics")).unwrap();
        let agent = d.join("agent");
        std::fs::write(&agent, script).unwrap();
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&agent, std::fs::Permissions::from_mode(0o755)).unwrap();
        d
    };
    let scenario = shipped_path("paper-case-i.toml");
    let with_bins = |bin_dir: &Path, extra: &[&str]| {
        let mut cmd = Command::new(bins.join("orchestrator"));
        cmd.env("SWARM_BIN_DIR", bin_dir)
            .args([
                "run",
                scenario.to_str().unwrap(),
                "--quiet",
                "--no-plots",
                "--out",
            ])
            .arg(dir.join("out"))
            .args(extra);
        cmd.output().unwrap()
    };

    // Agents that never connect: physics names each of them.
    let silent = fake("silent", "#!/bin/sh\nexec sleep 30\n");
    let o = with_bins(&silent, &["--connect-timeout-s", "1"]);
    assert!(!o.status.success());
    let err = stderr(&o);
    assert!(err.contains("start-up failed"), "{err}");
    for id in 1..=8 {
        assert!(
            err.contains(&format!("agent {id} (no measurement subscriber")),
            "{err}"
        );
    }

    // An agent process that exits at once: named with its status, without waiting out the
    // connect timeout.
    let failing = fake("failing", "#!/bin/sh\nexit 7\n");
    let started = Instant::now();
    let o = with_bins(&failing, &[]);
    assert!(!o.status.success());
    let err = stderr(&o);
    assert!(
        err.contains("agent process 0 (agents [1]): exit code 7"),
        "{err}"
    );
    assert!(started.elapsed() < Duration::from_secs(15));

    // No binaries at all.
    let empty = dir.join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    let o = with_bins(&empty, &[]);
    let err = stderr(&o);
    assert!(
        !o.status.success() && err.contains("cannot find the `physics` binary"),
        "{err}"
    );
    assert_eq!(iceoryx2_files(), before);
}

#[test]
fn ctrl_c_stops_the_run_cleanly_and_still_writes_the_report() {
    use std::os::unix::process::CommandExt;
    let _guard = serial();
    let before = iceoryx2_files();
    let dir = scratch("ctrl-c");
    let out = dir.join("out");
    let mut cmd = orchestrator();
    cmd.args([
        "run",
        shipped_path("paper-case-iii.toml").to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ])
    .stdout(Stdio::piped())
    .stderr(Stdio::piped())
    .process_group(0);
    let child = cmd.spawn().unwrap();
    wait_for("the run to start", Duration::from_secs(20), || {
        out.join(".run/physics-started").exists()
    });
    std::thread::sleep(Duration::from_millis(1500));
    // As a terminal does: SIGINT to the whole foreground process group.
    // SAFETY: kill(2) on the process group this test created.
    unsafe { libc::kill(-(child.id() as i32), libc::SIGINT) };
    let o = child.wait_with_output().unwrap();
    assert_eq!(o.status.code(), Some(130), "{}", stderr(&o));
    assert!(stderr(&o).contains("stopped by request"), "{}", stderr(&o));
    let report = json(&out.join("report.json"));
    let rt = &report["runtime"];
    assert_eq!(rt["status"], "stopped");
    let ticks = rt["ticks"].as_u64().unwrap();
    assert!(ticks > 500 && ticks < 30_000, "{ticks} ticks");
    assert_eq!(
        report["ticks"].as_u64().unwrap(),
        ticks,
        "the summary covers the ticks run"
    );
    for f in [
        "latency.json",
        "timeseries.csv",
        "latency.png",
        "trajectories.png",
    ] {
        assert!(out.join(f).is_file(), "{f}");
    }
    assert_eq!(iceoryx2_files(), before);
}

#[test]
fn more_deadline_misses_than_allowed_fail_the_run_after_writing_its_report() {
    let _guard = serial();
    let dir = scratch("max-misses");
    let scenario = dir.join("case-i-1s.toml");
    std::fs::write(&scenario, with_duration("paper-case-i.toml", 1.0)).unwrap();
    let out = dir.join("out");
    // A 1 us deadline: no command can make it.
    let o = run(&[
        "run",
        scenario.to_str().unwrap(),
        "--deadline-us",
        "1",
        "--max-deadline-misses",
        "10",
        "--quiet",
        "--no-plots",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    let err = stderr(&o);
    assert!(
        err.contains("deadline misses, more than --max-deadline-misses 10"),
        "{err}"
    );
    let report = json(&out.join("report.json"));
    let misses = report["runtime"]["deadline_misses"].as_u64().unwrap();
    assert!(misses > 10, "{misses}");
    let late: u64 = report["runtime"]["agents"]
        .as_array()
        .unwrap()
        .iter()
        .map(|a| a["late_discarded"].as_u64().unwrap())
        .sum();
    assert!(
        late > 0,
        "commands that missed their tick arrive later and are discarded"
    );
}
