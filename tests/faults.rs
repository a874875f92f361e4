//! Faults and their reports, through the real binaries: a dead agent, a killed run's stale
//! files, start-up failures, Ctrl-C, a deadline-miss limit. After each, no file of the run
//! may remain.

use integration_tests::{
    child_with, iceoryx2_files, json, orchestrator, run_args, run_swarm, scratch, serial,
    shipped_path, stderr, wait_for, with_duration, QUIET, QUIET_LOCKSTEP,
};
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

#[test]
fn a_dead_agent_is_detected_reported_and_survived() {
    let _guard = serial();
    let before = iceoryx2_files();
    let dir = scratch("agent-death");
    let scenario = dir.join("case-iii-4s.toml");
    std::fs::write(&scenario, with_duration("paper-case-iii.toml", 4.0)).unwrap();
    let out = dir.join("out");
    let child = orchestrator()
        .args(run_args(
            &scenario,
            &out,
            &[
                "--no-plots",
                "--safe-stop-after",
                "50",
                "--restart",
                "never",
            ],
        ))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    wait_for("the run to start", Duration::from_secs(20), || {
        out.join(".run/physics-started").exists()
    });
    std::thread::sleep(Duration::from_millis(1000));
    let victim = child_with(child.id(), "--process 3 ").expect("agent process 3 (agent 4)");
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
    // Every miss is explained; the dead agent's as no answer, a fault of the agent's: at
    // least every tick it was braked for (a loaded machine adds misses of other kinds before
    // the kill, so the share of its misses is no count to assert).
    let split = &rt["misses"];
    assert_eq!(
        split["total"].as_u64().unwrap(),
        rt["deadline_misses"].as_u64().unwrap()
    );
    assert!(split["agent_down"].as_u64().unwrap() >= safe, "{split}");
    assert_eq!(split["unexplained"], 0, "{split}");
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
    cmd.args(run_args(&shipped_path("paper-case-iii.toml"), &out, &QUIET))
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
    let r = run_swarm(&scenario, &next, &QUIET_LOCKSTEP);
    assert!(r.status.success(), "{}", stderr(&r));
    let report = json(&next.join("report.json"));
    assert!(
        report["runtime"]["stale_iceoryx2_runs_removed"]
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
        Command::new(bins.join("orchestrator"))
            .env("SWARM_BIN_DIR", bin_dir)
            .args(run_args(
                &scenario,
                &dir.join("out"),
                &[QUIET.as_slice(), extra].concat(),
            ))
            .output()
            .unwrap()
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
    cmd.args(run_args(&shipped_path("paper-case-iii.toml"), &out, &[]))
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
    let o = run_swarm(
        &scenario,
        &out,
        &[
            QUIET.as_slice(),
            &["--deadline-us", "1", "--max-deadline-misses", "10"],
        ]
        .concat(),
    );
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
    // No loop fits in 1 us: physics's own publishing takes the whole deadline, the runtime's,
    // but for ticks released into a stall of the machine (the platform's), and an agent the
    // machine stalled over the run's last ticks, with no answer out.
    let split = &report["runtime"]["misses"];
    assert_eq!(split["total"].as_u64().unwrap(), misses, "{split}");
    let count = |k: &str| split[k].as_u64().unwrap();
    assert_eq!(count("controller"), 0, "{split}");
    assert_eq!(
        count("runtime") + count("platform") + count("agent_down"),
        misses,
        "{split}"
    );
    assert!(count("runtime") > misses / 2, "{split}");
    let rows = std::fs::read_to_string(out.join("misses.csv")).unwrap();
    assert!(rows.lines().skip(1).all(|l| !l.ends_with(",controller")));

    let o = run_swarm(
        &scenario,
        &dir.join("runtime"),
        &[
            QUIET.as_slice(),
            &["--deadline-us", "1", "--max-runtime-misses", "10"],
        ]
        .concat(),
    );
    assert!(!o.status.success());
    let err = stderr(&o);
    assert!(
        err.contains("misses caused by the runtime, more than --max-runtime-misses 10"),
        "{err}"
    );
}
