//! Supervision through the real binaries: a killed agent process is restarted and rejoins, a
//! stopped one is found hung, killed and restarted, a spent restart budget ends in a safe stop,
//! a killed physics process still leaves its report, and a short chaos soak keeps rigidity.
//! Counts and files only, no latency limits.

use integration_tests::{
    case_iii, child_with, json, orchestrator, signal, start_run, stderr, wait_for, Isolated,
    ANY_PACE,
};
use std::path::{Path, PathBuf};
use std::process::{Child, Output};
use std::time::Duration;

/// Case (iii) cut to `seconds`, run over processes in real time into `dir/out` with `extra`.
fn start(dir: &Path, seconds: f64, extra: &[&str]) -> (Child, PathBuf) {
    let out = dir.join("out");
    let flags = [ANY_PACE.as_slice(), extra].concat();
    (start_run(&case_iii(dir, seconds), &out, &flags), out)
}

/// The pid of agent process `process` of the run whose orchestrator is `parent`.
fn agent_process(parent: u32, process: usize) -> u32 {
    child_with(parent, &format!("--process {process} ")).expect("the agent process runs")
}

/// Waits until agent process `process` runs with another pid than `old`; returns it.
fn restarted(parent: u32, process: usize, old: u32) -> u32 {
    let mut new = old;
    wait_for("the restart", Duration::from_secs(10), || {
        new = child_with(parent, &format!("--process {process} ")).unwrap_or(old);
        new != old
    });
    new
}

fn report(out: &Path) -> serde_json::Value {
    json(&out.join("report.json"))
}

fn agent_counts(report: &serde_json::Value, id: u64) -> &serde_json::Value {
    report["runtime"]["agents"]
        .as_array()
        .unwrap()
        .iter()
        .find(|a| a["id"] == id)
        .unwrap()
}

fn finished(child: Child) -> Output {
    child.wait_with_output().unwrap()
}

#[test]
fn a_killed_agent_process_is_restarted_and_rejoins_before_the_end() {
    let t = Isolated::new("restart-crash");
    let dir = &t.dir;
    let (child, out) = start(dir, 5.0, &[]);
    std::thread::sleep(Duration::from_millis(1500));
    let victim = agent_process(child.id(), 3);
    signal(victim, libc::SIGKILL);
    let o = finished(child);
    assert!(
        o.status.success(),
        "a rejoined agent is no fault: {}",
        stderr(&o)
    );
    let r = report(&out);
    let rt = &r["runtime"];
    let restarts = rt["restarts"].as_array().unwrap();
    assert_eq!(restarts.len(), 1, "{restarts:?}");
    let x = &restarts[0];
    assert_eq!(
        (x["process"].as_u64(), x["kind"].as_str()),
        (Some(3), Some("crash"))
    );
    assert!(x["status"].as_str().unwrap().contains("signal 9"));
    let rejoined = x["first_accepted_tick"].as_u64().expect("it rejoined");
    assert!(rejoined > x["failed_tick"].as_u64().unwrap() && rejoined < 5000);
    assert!(x["spawned_ns"].as_u64().unwrap() >= x["detected_ns"].as_u64().unwrap());
    assert!(x["first_accepted_ns"].as_u64().unwrap() > x["spawned_ns"].as_u64().unwrap());
    assert_eq!(rt["restart_counts"][3], 1);
    assert_eq!(
        rt["faults"]["agent_process_deaths"]
            .as_array()
            .unwrap()
            .len(),
        0
    );
    // Agent 4 answered again: fewer misses than the ticks after the kill.
    let four = agent_counts(&r, 4);
    let (accepted, missed) = (
        four["accepted"].as_u64().unwrap(),
        four["deadline_misses"].as_u64().unwrap(),
    );
    assert_eq!(
        accepted + missed + four["coasted_ticks"].as_u64().unwrap(),
        5000
    );
    assert!(
        missed < 3000,
        "agent 4 missed {missed} ticks: it never came back"
    );
    assert!(out.join("hgrm/rejoin.hgrm").is_file());
    assert!(String::from_utf8_lossy(&o.stdout).is_empty(), "--quiet");
    t.assert_no_files_left();
}

#[test]
fn a_stopped_agent_process_is_found_hung_killed_and_restarted() {
    let t = Isolated::new("restart-hang");
    let dir = &t.dir;
    let (child, out) = start(dir, 5.0, &["--hang-after", "200ms"]);
    std::thread::sleep(Duration::from_millis(1500));
    let victim = agent_process(child.id(), 2);
    signal(victim, libc::SIGSTOP);
    let o = finished(child);
    assert!(o.status.success(), "{}", stderr(&o));
    let r = report(&out);
    let restarts = r["runtime"]["restarts"].as_array().unwrap();
    assert_eq!(restarts.len(), 1, "{restarts:?}");
    let x = &restarts[0];
    assert_eq!(
        (x["process"].as_u64(), x["kind"].as_str()),
        (Some(2), Some("hang"))
    );
    assert!(x["status"].as_str().unwrap().contains("signal 9"), "killed");
    assert!(x["first_accepted_tick"].as_u64().is_some(), "it rejoined");
    // Found within the hang limit plus the supervisor's polling, not at the end of the run.
    let detect_ms =
        (x["detected_ns"].as_u64().unwrap() - x["failed_ns"].as_u64().unwrap()) / 1_000_000;
    assert!(
        (200..2000).contains(&detect_ms),
        "detected {detect_ms} ms after it went silent"
    );
    t.assert_no_files_left();
}

#[test]
fn a_spent_restart_budget_ends_in_a_safe_stop_and_fails_the_run() {
    let t = Isolated::new("restart-budget");
    let dir = &t.dir;
    let (child, out) = start(
        dir,
        6.0,
        &["--max-restarts", "1", "--safe-stop-after", "50"],
    );
    std::thread::sleep(Duration::from_millis(1000));
    let first = agent_process(child.id(), 3);
    signal(first, libc::SIGKILL);
    let second = restarted(child.id(), 3, first);
    std::thread::sleep(Duration::from_millis(500));
    signal(second, libc::SIGKILL);
    let o = finished(child);
    assert!(!o.status.success(), "a robot lost for good fails the run");
    let err = stderr(&o);
    assert!(
        err.contains("agent process died") && err.contains("agents [4]"),
        "{err}"
    );
    let r = report(&out);
    let rt = &r["runtime"];
    let restarts = rt["restarts"].as_array().unwrap();
    assert_eq!(restarts.len(), 2);
    assert!(restarts[0]["first_accepted_ns"].as_u64().is_some());
    assert!(
        restarts[1]["spawned_ns"].is_null(),
        "no restart past the budget"
    );
    assert_eq!(rt["restart_counts"][3], 1);
    assert_eq!(
        rt["faults"]["agent_process_deaths"]
            .as_array()
            .unwrap()
            .len(),
        1
    );
    let braked = rt["faults"]["events"]
        .as_array()
        .unwrap()
        .iter()
        .any(|e| e["agent"] == 4 && e["kind"] == "safe-stop");
    assert!(braked, "agent 4 is braked to a safe stop");
    assert!(agent_counts(&r, 4)["safe_stop_ticks"].as_u64().unwrap() > 1000);
    t.assert_no_files_left();
}

#[test]
fn a_short_chaos_soak_survives_a_kill_every_two_seconds_and_keeps_rigidity() {
    let t = Isolated::new("chaos-soak");
    let dir = &t.dir;
    let out = dir.join("out");
    let o = orchestrator()
        .arg("soak")
        .arg(integration_tests::shipped_path("circle-case-iii.toml"))
        .args([
            "--duration",
            "20s",
            "--chaos",
            "kill-every=2s,seed=3",
            "--max-restarts",
            "10",
            "--require-rigid",
            "--max-rejoin-ms",
            "2000",
            "--status-every-s",
            "5",
            "--no-plots",
            "--out",
        ])
        .arg(&out)
        .args(ANY_PACE)
        .output()
        .unwrap();
    let err = stderr(&o);
    assert!(
        o.status.success(),
        "{err}\n{}",
        String::from_utf8_lossy(&o.stdout)
    );
    assert!(
        err.lines()
            .any(|l| l.starts_with("t ") && l.contains("restarts")),
        "{err}"
    );
    let soak = json(&out.join("soak.json"));
    assert_eq!(soak["passed"], true);
    let faults = soak["faults"].as_array().unwrap();
    let kills = faults.iter().filter(|f| f["injected"] == "kill").count();
    assert!(kills >= 8, "a kill every 2 s for 20 s: {kills}");
    for f in faults {
        // Besides the kills, a loaded VM can hold a live process silent past the threshold:
        // then it is a hang nobody injected, restarted like any, with what the supervisor saw.
        if f["injected"] == "kill" {
            assert_eq!(f["kind"], "crash", "{f}");
        } else {
            assert_eq!(
                (&f["kind"], &f["injected"]),
                (&"hang".into(), &serde_json::Value::Null),
                "{f}"
            );
            assert!(f["silence_state"].is_string(), "{f}");
        }
        assert!(
            f["first_accepted_ns"].as_u64().is_some() || f == faults.last().unwrap(),
            "{f}"
        );
    }
    assert!(soak["rigidity_lost_intervals"]
        .as_array()
        .unwrap()
        .is_empty());
    assert_eq!(soak["chaos"]["seed"], 3);
    t.assert_no_files_left();
}
