//! The agent binary's own start-up errors (the orchestrator tests cover it in a run).

use std::process::Command;

fn scenario() -> String {
    format!(
        "{}/../scenarios/paper-case-iii.toml",
        env!("CARGO_MANIFEST_DIR")
    )
}

fn agent(args: &[&str]) -> (bool, String) {
    let dir = std::env::temp_dir();
    let o = Command::new(env!("CARGO_BIN_EXE_agent"))
        .args(["--run-id", "clitest", "--status-dir", dir.to_str().unwrap()])
        .args(args)
        .output()
        .unwrap();
    (
        o.status.success(),
        String::from_utf8_lossy(&o.stderr).to_string(),
    )
}

#[test]
fn a_process_index_beyond_the_swarm_is_refused() {
    let (ok, err) = agent(&["--scenario", &scenario(), "--process", "8"]);
    assert!(!ok);
    assert!(
        err.contains("--process 8 is out of range: 8 agents at 1 per process make 8 processes"),
        "{err}"
    );
}

#[test]
fn without_physics_it_gives_up_after_the_connect_timeout_and_says_so() {
    let (ok, err) = agent(&[
        "--scenario",
        &scenario(),
        "--process",
        "2",
        "--connect-timeout-ms",
        "200",
    ]);
    assert!(!ok);
    assert!(
        err.contains("agents [3] could not connect") && err.contains("process/2/measurements"),
        "{err}"
    );
}

#[test]
fn a_missing_scenario_file_is_named() {
    let (ok, err) = agent(&["--scenario", "/nonexistent/s.toml", "--process", "0"]);
    assert!(!ok);
    assert!(err.contains("/nonexistent/s.toml"), "{err}");
}
