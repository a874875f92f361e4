//! The physics binary's own start-up errors (the orchestrator tests cover it in a run).

use std::process::Command;

#[test]
fn without_agents_it_names_every_agent_that_did_not_connect() {
    let dir = std::env::temp_dir().join(format!("physics-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let scenario = format!(
        "{}/../scenarios/paper-case-i.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    let o = Command::new(env!("CARGO_BIN_EXE_physics"))
        .args([
            "--scenario",
            &scenario,
            "--run-id",
            &format!("physcli{}", std::process::id()),
        ])
        .arg("--out")
        .arg(&dir)
        .arg("--status-dir")
        .arg(&dir)
        .args(["--connect-timeout-ms", "300"])
        .output()
        .unwrap();
    assert_eq!(
        o.status.code(),
        Some(3),
        "start-up failure has its own exit code"
    );
    let err = String::from_utf8_lossy(&o.stderr);
    for id in 1..=8 {
        assert!(
            err.contains(&format!(
                "agent {id} (no measurement subscriber, command publisher, wake listener)"
            )),
            "{err}"
        );
    }
    let result = std::fs::read_to_string(dir.join("physics.json")).unwrap();
    assert!(result.contains("\"status\":\"startup-failed\""), "{result}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_bad_scenario_is_reported_with_its_file() {
    let o = Command::new(env!("CARGO_BIN_EXE_physics"))
        .args([
            "--scenario",
            "/nonexistent/x.toml",
            "--run-id",
            "x",
            "--out",
            "/tmp",
            "--status-dir",
            "/tmp",
        ])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("/nonexistent/x.toml"));
}
