//! However a run ends (its orchestrator killed, its physics killed or stopped from outside, a
//! closed or full terminal, a full disk) it ends cleanly: no panic, no orphaned process, no
//! iceoryx2 file left, and a report that says how it ended. Bad values are refused with the rule.

use integration_tests::{
    case_iii, child_with, json, orchestrator, run, scratch, shipped_path, signal, start_run,
    stderr, wait_for, Isolated,
};
use std::io::{BufRead, BufReader};
use std::process::Stdio;
use std::time::Duration;

/// Every process whose command line holds `needle`.
fn processes_with(needle: &str) -> Vec<u32> {
    std::fs::read_dir("/proc")
        .unwrap()
        .flatten()
        .filter_map(|e| e.file_name().to_string_lossy().parse::<u32>().ok())
        .filter(|pid| {
            let cmdline = std::fs::read(format!("/proc/{pid}/cmdline")).unwrap_or_default();
            String::from_utf8_lossy(&cmdline)
                .replace('\0', " ")
                .contains(needle)
        })
        .collect()
}

/// The `--run-id` a process of a run was started with.
fn run_id_of(pid: u32) -> String {
    let cmdline = std::fs::read(format!("/proc/{pid}/cmdline")).unwrap();
    let args: Vec<String> = String::from_utf8_lossy(&cmdline)
        .split('\0')
        .map(str::to_string)
        .collect();
    let k = args.iter().position(|a| a == "--run-id").unwrap();
    args[k + 1].clone()
}

#[test]
fn no_process_outlives_a_killed_orchestrator() {
    let t = Isolated::new("orchestrator-killed");
    let dir = &t.dir;
    let out = dir.join("out");
    let child = start_run(&case_iii(dir, 30.0), &out, &[]);
    let run_id = run_id_of(child_with(child.id(), "physics --scenario").expect("physics runs"));
    signal(child.id(), libc::SIGKILL);
    let _ = child.wait_with_output();
    wait_for(
        "physics and the agents to follow their orchestrator",
        Duration::from_secs(10),
        || processes_with(&format!("--run-id {run_id} ")).is_empty(),
    );
    // The next run cleans what the killed one left and starts.
    let next = run(&[
        "run",
        case_iii(dir, 1.0).to_str().unwrap(),
        "--mode",
        "lockstep",
        "--quiet",
        "--no-plots",
        "--out",
        dir.join("next").to_str().unwrap(),
    ]);
    assert!(next.status.success(), "{}", stderr(&next));
}

#[test]
fn a_killed_physics_still_leaves_a_report_and_no_process_or_file() {
    let t = Isolated::new("physics-killed");
    let dir = &t.dir;
    let out = dir.join("out");
    let child = start_run(&case_iii(dir, 30.0), &out, &[]);
    std::thread::sleep(Duration::from_millis(2500));
    let physics = child_with(child.id(), "physics --scenario").expect("physics runs");
    let run_id = run_id_of(physics);
    signal(physics, libc::SIGKILL);
    let o = child.wait_with_output().unwrap();
    assert!(!o.status.success(), "a run whose physics died fails");
    let err = stderr(&o);
    assert!(err.contains("physics died (killed by signal 9)"), "{err}");
    let report = json(&out.join("report.json"));
    let c = &report["completion"];
    assert_eq!(c["ended"], "physics died (killed by signal 9)");
    assert_eq!(c["complete"], false);
    assert_eq!(c["summary_source"], "timeseries");
    assert_eq!(report["runtime"]["status"], "died");
    let ticks = report["ticks"].as_u64().unwrap();
    assert!((1000..30_000).contains(&ticks), "{ticks} ticks recorded");
    // The streamed time series holds whole rows only, and the report covers them.
    let csv = std::fs::read_to_string(out.join("timeseries.csv")).unwrap();
    let width = csv.lines().next().unwrap().split(',').count();
    assert!(csv.ends_with('\n'));
    assert!(csv.lines().all(|l| l.split(',').count() == width));
    let last_t: f64 = csv
        .lines()
        .last()
        .unwrap()
        .split(',')
        .next()
        .unwrap()
        .parse()
        .unwrap();
    assert_eq!(report["duration_s"].as_f64().unwrap(), last_t);
    assert!(!out.join(".run").exists() && !out.join("physics.json").exists());
    assert!(
        processes_with(&format!("--run-id {run_id} ")).is_empty(),
        "agents stopped"
    );
    t.assert_no_files_left();
}

#[test]
fn physics_stopped_from_outside_is_no_success_and_its_stall_is_its_own() {
    let t = Isolated::new("physics-signals");
    let dir = &t.dir;
    let out = dir.join("out");
    let child = start_run(&case_iii(dir, 6.0), &out, &[]);
    std::thread::sleep(Duration::from_millis(1500));
    let physics = child_with(child.id(), "physics --scenario").expect("physics runs");
    // A stall of physics (SIGSTOP for 300 ms): the ticks it could not serve are coasted and
    // counted as its own, not as the agents' misses, and no agent is taken for hung.
    signal(physics, libc::SIGSTOP);
    std::thread::sleep(Duration::from_millis(300));
    signal(physics, libc::SIGCONT);
    std::thread::sleep(Duration::from_millis(1000));
    signal(physics, libc::SIGTERM);
    let o = child.wait_with_output().unwrap();
    assert!(
        !o.status.success(),
        "physics stopped from outside is no success"
    );
    let err = stderr(&o);
    assert!(
        err.contains("physics stopped by a signal from outside"),
        "{err}"
    );
    let report = json(&out.join("report.json"));
    let rt = &report["runtime"];
    assert_eq!(rt["status"], "stopped");
    assert_eq!(report["completion"]["complete"], false);
    let lp = &rt["loop"];
    assert!(lp["stalls"].as_u64().unwrap() >= 1, "{lp}");
    let coasted = lp["stalled_ticks"].as_u64().unwrap();
    assert!(coasted >= 250, "the 300 ms stall coasted {coasted} ticks");
    assert!(lp["max_stall_ns"].as_u64().unwrap() >= 250_000_000);
    assert!(
        rt["restarts"].as_array().unwrap().is_empty(),
        "no agent was hung: {}",
        rt["restarts"]
    );
    for a in rt["agents"].as_array().unwrap() {
        assert_eq!(a["coasted_ticks"].as_u64().unwrap(), coasted);
    }
    // Charged to an agent, the stall would be a run of ~300 unanswered ticks in misses.csv; a
    // loaded machine's own misses come in runs far shorter than the stall.
    let misses = std::fs::read_to_string(out.join("misses.csv")).unwrap();
    let mut rows = misses.lines();
    let header: Vec<&str> = rows.next().unwrap().split(',').collect();
    let column = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let (agent, ticks) = (column("agent_id"), column("ticks"));
    for row in rows {
        let fields: Vec<&str> = row.split(',').collect();
        let run: u64 = fields[ticks].parse().unwrap();
        assert!(
            run < 250,
            "agent {} was charged the stall: {row}",
            fields[agent]
        );
    }
    t.assert_no_files_left();
}

#[test]
fn a_run_that_coasted_more_than_allowed_fails_by_its_limit() {
    let t = Isolated::new("coasting-limit");
    let out = t.dir.join("out");
    let child = start_run(&case_iii(&t.dir, 3.0), &out, &["--max-coasted-pct", "20"]);
    std::thread::sleep(Duration::from_millis(1000));
    let physics = child_with(child.id(), "physics --scenario").expect("physics runs");
    // Physics stopped for 900 ms of a 3 s run: it coasts about 30 % of the ticks.
    signal(physics, libc::SIGSTOP);
    std::thread::sleep(Duration::from_millis(900));
    signal(physics, libc::SIGCONT);
    let o = child.wait_with_output().unwrap();
    assert!(!o.status.success());
    let err = stderr(&o);
    assert!(err.contains("more than --max-coasted-pct 20"), "{err}");
    let report = json(&out.join("report.json"));
    let coasted = report["runtime"]["loop"]["stalled_ticks"].as_u64().unwrap();
    assert!(coasted >= 800, "the 900 ms stall coasted {coasted} ticks");
    t.assert_no_files_left();
}

#[test]
fn a_closed_or_full_terminal_never_panics_the_orchestrator() {
    let t = Isolated::new("closed-terminal");
    let dir = &t.dir;
    // The result of `validate` is what it prints: a full stdout fails it, with a message.
    let full = std::fs::OpenOptions::new()
        .write(true)
        .open("/dev/full")
        .unwrap();
    let o = orchestrator()
        .args([
            "validate",
            shipped_path("paper-case-iii.toml").to_str().unwrap(),
        ])
        .stdout(full)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("cannot write the result to standard output"));
    // `sim` into a closed pipe still writes its files.
    let mut sim = orchestrator()
        .args([
            "sim",
            case_iii(dir, 2.0).to_str().unwrap(),
            "--no-plots",
            "--out",
        ])
        .arg(dir.join("sim"))
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    drop(sim.stdout.take());
    let status = sim.wait().unwrap();
    assert!(status.success(), "{status}");
    assert!(dir.join("sim/report.json").is_file());
    // A soak whose terminal goes away after two lines runs to its end and writes soak.json.
    let mut soak = orchestrator()
        .arg("soak")
        .arg(shipped_path("circle-case-iii.toml"))
        .args([
            "--duration",
            "6",
            "--status-every-s",
            "1",
            "--no-plots",
            "--out",
        ])
        .arg(dir.join("soak"))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut lines = BufReader::new(soak.stderr.take().unwrap()).lines();
    let _ = lines.next();
    let _ = lines.next();
    drop(lines);
    drop(soak.stdout.take());
    let status = soak.wait().unwrap();
    assert_ne!(status.code(), Some(101), "the orchestrator panicked");
    assert!(dir.join("soak/soak.json").is_file());
    assert!(dir.join("soak/report.json").is_file());
}

/// The run's report says it was stopped, and nothing of it is left.
fn assert_stopped_cleanly(t: &Isolated, out: &std::path::Path, o: &std::process::Output) {
    assert_ne!(o.status.code(), Some(101), "the orchestrator panicked");
    let report = json(&out.join("report.json"));
    assert_eq!(
        report["completion"]["ended"], "stopped by request",
        "{}",
        report["completion"]
    );
    assert!(!out.join(".run").exists(), "the hand-over files went");
    t.assert_no_files_left();
}

#[test]
fn sighup_and_a_closed_terminal_end_a_run_with_its_report_and_nothing_left() {
    let t = Isolated::new("sighup");
    let dir = &t.dir;
    let out = dir.join("hup");
    let child = start_run(&case_iii(dir, 30.0), &out, &[]);
    wait_for("the run to start", Duration::from_secs(30), || {
        out.join(".run/physics-started").exists()
    });
    signal(child.id(), libc::SIGHUP);
    let o = child.wait_with_output().unwrap();
    assert_stopped_cleanly(&t, &out, &o);

    // A terminal that closes: the run is the session leader of a pseudo-terminal whose master
    // side goes away, so the kernel hangs the terminal up on the run and all its processes.
    let out = dir.join("pty");
    let (mut master, mut slave) = (-1, -1);
    // SAFETY: openpty fills two descriptors; the null arguments ask for defaults.
    let opened = unsafe {
        libc::openpty(
            &mut master,
            &mut slave,
            std::ptr::null_mut(),
            std::ptr::null(),
            std::ptr::null(),
        )
    };
    assert_eq!(opened, 0, "openpty");
    // Neither side leaks into the run: the terminal must close when this test closes it.
    // SAFETY: fcntl on descriptors this test owns.
    unsafe {
        libc::fcntl(master, libc::F_SETFD, libc::FD_CLOEXEC);
        libc::fcntl(slave, libc::F_SETFD, libc::FD_CLOEXEC);
    }
    let mut cmd = orchestrator();
    cmd.args(integration_tests::run_args(&case_iii(dir, 30.0), &out, &[]));
    // SAFETY: each descriptor is duplicated for the child's standard streams.
    unsafe {
        use std::os::fd::FromRawFd;
        use std::os::unix::process::CommandExt;
        cmd.stdin(Stdio::from_raw_fd(libc::dup(slave)))
            .stdout(Stdio::from_raw_fd(libc::dup(slave)))
            .stderr(Stdio::from_raw_fd(libc::dup(slave)))
            .pre_exec(|| {
                // A session of its own with the terminal as its controlling terminal.
                if libc::setsid() < 0 || libc::ioctl(0, libc::TIOCSCTTY, 0) < 0 {
                    return Err(std::io::Error::last_os_error());
                }
                Ok(())
            });
    }
    let mut child = cmd.spawn().unwrap();
    // SAFETY: our copy of the slave side is not used again; the master is read without
    // blocking, so the run never waits on a full terminal.
    unsafe {
        libc::close(slave);
        libc::fcntl(master, libc::F_SETFL, libc::O_NONBLOCK);
    }
    let drain = || {
        let mut buf = [0u8; 4096];
        // SAFETY: reads into a local buffer until the terminal has nothing more.
        while unsafe { libc::read(master, buf.as_mut_ptr().cast(), buf.len()) } > 0 {}
    };
    wait_for(
        "the run in the terminal to start",
        Duration::from_secs(30),
        || {
            drain();
            out.join(".run/physics-started").exists()
        },
    );
    // SAFETY: the last descriptor of the master side: the kernel hangs the terminal up.
    unsafe { libc::close(master) };
    let status = child.wait().unwrap();
    let o = std::process::Output {
        status,
        stdout: Vec::new(),
        stderr: Vec::new(),
    };
    assert_stopped_cleanly(&t, &out, &o);
}

#[test]
fn a_full_disk_is_reported_not_hidden() {
    let dir = scratch("full-disk");
    let disk = dir.join("tiny");
    std::fs::create_dir_all(&disk).unwrap();
    let mounted = std::process::Command::new("mount")
        .args(["-t", "tmpfs", "-o", "size=1m", "tmpfs"])
        .arg(&disk)
        .status()
        .is_ok_and(|s| s.success());
    if !mounted {
        // Never a silent pass: only a run that says it has no root skips this test.
        assert!(
            std::env::var_os("SWARM_TESTS_WITHOUT_ROOT").is_some(),
            "cannot mount a 1 MiB tmpfs to fill (needs root); set SWARM_TESTS_WITHOUT_ROOT=1 to skip this test"
        );
        eprintln!("skipped: cannot mount a small tmpfs here (SWARM_TESTS_WITHOUT_ROOT is set)");
        return;
    }
    let o = orchestrator()
        .args([
            "sim",
            shipped_path("paper-case-iii.toml").to_str().unwrap(),
            "--out",
        ])
        .arg(&disk)
        .output()
        .unwrap();
    let report = std::fs::read_to_string(disk.join("report.json"));
    let _ = std::process::Command::new("umount").arg(&disk).status();
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("timeseries.csv"), "{}", stderr(&o));
    let report: serde_json::Value = serde_json::from_str(&report.unwrap()).unwrap();
    assert_eq!(report["completion"]["complete"], false);
    let failed = report["completion"]["failed_outputs"].as_array().unwrap();
    assert!(
        failed.iter().any(|f| f["file"] == "timeseries.csv"),
        "{failed:?}"
    );
    // A recorded run and a recorded sim fill a 1 MiB disk with their recording: the space held
    // for the report from the start still takes it, and it names what could not be written.
    let _t = Isolated::new("full-disk-recorded");
    for (what, args) in [
        (
            "run",
            vec!["run", "--mode", "lockstep", "--quiet", "--no-plots"],
        ),
        ("sim", vec!["sim", "--quiet", "--no-plots"]),
    ] {
        let mounted = std::process::Command::new("mount")
            .args(["-t", "tmpfs", "-o", "size=1m", "tmpfs"])
            .arg(&disk)
            .status()
            .is_ok_and(|s| s.success());
        assert!(mounted);
        let o = orchestrator()
            .args(&args)
            .arg(case_iii(&dir, 3.0))
            .args(["--record", "full", "--out"])
            .arg(&disk)
            .output()
            .unwrap();
        let report = std::fs::read_to_string(disk.join("report.json"));
        let _ = std::process::Command::new("umount").arg(&disk).status();
        assert_eq!(o.status.code(), Some(1), "{what}: {}", stderr(&o));
        let report: serde_json::Value = serde_json::from_str(&report.unwrap()).unwrap();
        let failed = report["completion"]["failed_outputs"].as_array().unwrap();
        assert!(
            failed.iter().any(|f| f["file"] == "recording.mcap"),
            "{what}: {failed:?}"
        );
    }
}

#[test]
fn values_that_cannot_be_meant_are_refused_with_their_rule() {
    let dir = scratch("bad-values");
    let scenario = case_iii(&dir, 1.0);
    let s = scenario.to_str().unwrap();
    let out = dir.join("out");
    let o = out.to_str().unwrap();
    for (args, expected) in [
        (
            vec!["run", s, "--out", o, "--deadline-us", "18446744073709552"],
            "--deadline-us is 18446744073709552: the deadline must be at least 1 us and at most the tick period (1000 us)",
        ),
        (vec!["run", s, "--out", o, "--deadline-us", "0"], "--deadline-us is 0"),
        (vec!["run", s, "--out", o, "--deadline-us", "1001"], "at most the tick period"),
        (
            vec!["run", s, "--out", o, "--connect-timeout-s", "1e300"],
            "--connect-timeout-s is 1e300",
        ),
        (
            vec!["run", s, "--out", o, "--connect-timeout-s", "1e17"],
            "--connect-timeout-s is 1e17",
        ),
        (vec!["soak", s, "--out", o, "--duration", "1e20"], "--duration \"1e20\""),
        (
            vec!["soak", s, "--out", o, "--duration", "10", "--status-every-s", "1e300"],
            "--status-every-s is 1e300",
        ),
        (vec!["run", s, "--out", o, "--hang-after", "soon"], "--hang-after \"soon\""),
        (
            vec!["run", s, "--out", o, "--hang-after", "1ms"],
            "--hang-after is 1ms: it must be at least 20ms",
        ),
        (
            vec!["run", s, "--out", o, "--max-coasted-pct", "120"],
            "--max-coasted-pct is 120: it must be a percentage from 0 to 100",
        ),
        (
            vec!["run", s, "--out", o, "--physics-core", "99"],
            "--physics-core is 99: this process may run on cores",
        ),
    ] {
        let r = run(&args);
        let err = stderr(&r);
        assert_eq!(r.status.code(), Some(1), "{args:?}: {err}");
        assert!(err.contains(expected), "{args:?}: {err}");
        assert!(!err.contains("--connect-timeout-ms"), "a flag the user never typed: {err}");
    }
    // Scenario values that cannot be meant, each refused by `validate` with its field and rule.
    let original = std::fs::read_to_string(&scenario).unwrap();
    for (from, to, expected) in [
        (
            "dt = 0.001",
            "dt = 0.0007",
            "must be a whole number of steps of dt = 0.0007",
        ),
        ("desired = [", "desired = [\"z\", ", "invalid type"),
        ("dt = 0.001", "dt = 0.000001", "simulation.dt is 0.000001 s"),
    ] {
        let bad = dir.join("bad.toml");
        assert!(original.contains(from), "{from}");
        std::fs::write(&bad, original.replacen(from, to, 1)).unwrap();
        let command = if to.contains("0.000001") {
            "run"
        } else {
            "validate"
        };
        let r =
            run(&[command, bad.to_str().unwrap(), "--out", o]
                [..if command == "run" { 4 } else { 2 }]);
        assert_eq!(r.status.code(), Some(1), "{to}: {}", stderr(&r));
        assert!(stderr(&r).contains(expected), "{to}: {}", stderr(&r));
    }
    // A scenario name that would leave out/.
    let text = std::fs::read_to_string(&scenario)
        .unwrap()
        .replace("name = \"paper-case-iii\"", "name = \"../../x\"");
    let escape = dir.join("escape.toml");
    std::fs::write(&escape, text).unwrap();
    let r = run(&["sim", escape.to_str().unwrap(), "--no-plots"]);
    assert_eq!(r.status.code(), Some(1));
    assert!(stderr(&r).contains("plain file name"), "{}", stderr(&r));
}

#[test]
fn a_physics_process_that_records_no_tick_is_killed_and_the_run_reported() {
    let t = Isolated::new("physics-hung");
    let dir = &t.dir;
    let out = dir.join("out");
    let child = start_run(&case_iii(dir, 30.0), &out, &[]);
    std::thread::sleep(Duration::from_millis(1000));
    let physics = child_with(child.id(), "physics --scenario").expect("physics runs");
    let run_id = run_id_of(physics);
    signal(physics, libc::SIGSTOP);
    let o = child.wait_with_output().unwrap();
    assert!(!o.status.success());
    let err = stderr(&o);
    assert!(
        err.contains("physics hung (no tick recorded for 5 s) and was killed"),
        "{err}"
    );
    let report = json(&out.join("report.json"));
    assert_eq!(report["runtime"]["status"], "died");
    assert!(
        report["runtime"]["restarts"].as_array().unwrap().is_empty(),
        "no agent blamed"
    );
    assert!(processes_with(&format!("--run-id {run_id} ")).is_empty());
    t.assert_no_files_left();
}

#[test]
fn agents_killed_at_any_point_of_start_up_leave_no_file() {
    let t = Isolated::new("startup-kills");
    let scenario = case_iii(&t.dir, 2.0);
    // Kills this close together land in every step of a process's start-up: creating its
    // node, its services' segments, its ports.
    for every in ["1ms", "5ms", "20ms"] {
        let out = t.dir.join(every);
        let chaos = format!("kill-every={every},seed=3");
        let mut child = orchestrator()
            .args(["soak", scenario.to_str().unwrap(), "--duration", "2"])
            .args([
                "--status-every-s",
                "1",
                "--chaos",
                &chaos,
                "--quiet",
                "--no-plots",
            ])
            .arg("--out")
            .arg(&out)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        // A cleanup that blocked on a half-made segment would hang the supervisor here.
        let ended = (0..3000).any(|_| {
            std::thread::sleep(Duration::from_millis(20));
            child.try_wait().unwrap().is_some()
        });
        if !ended {
            let _ = child.kill();
            panic!("the soak with kills every {every} did not end within 60 s");
        }
        let report = json(&out.join("report.json"));
        let runtime = &report["runtime"];
        assert!(
            runtime["restarts"].as_array().unwrap().len() >= 8,
            "{every}"
        );
        assert_eq!(runtime["iceoryx2_files_not_removed"], 0, "{every}");
        t.assert_no_files_left();
    }
}
