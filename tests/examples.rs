//! The examples of docs/GUIDE.md run as a user would run them: the embedded controller flies
//! the case, and a controller of one's own runs under sim, lockstep processes and replay.

use std::path::PathBuf;
use std::process::Command;

/// `target/<profile>/examples/<name>`, built by `cargo test --workspace`.
fn example(name: &str) -> PathBuf {
    let exe = std::env::current_exe().expect("the test's own path");
    let profile = exe
        .parent()
        .and_then(|deps| deps.parent())
        .expect("target/<profile>/deps");
    profile.join("examples").join(name)
}

fn run(name: &str, args: &[&str]) -> String {
    let path = example(name);
    assert!(
        path.is_file(),
        "{} is not built: run cargo test --workspace",
        path.display()
    );
    let o = Command::new(&path)
        .args(args)
        .output()
        .expect("start the example");
    let stdout = String::from_utf8_lossy(&o.stdout).to_string();
    assert!(
        o.status.success(),
        "{name} failed: {}\n{stdout}\n{}",
        o.status,
        String::from_utf8_lossy(&o.stderr)
    );
    stdout
}

#[test]
fn the_embedded_controller_flies_the_formation() {
    let out = run("embed_controller", &[]);
    let error: f64 = out
        .split("formation error ")
        .nth(1)
        .and_then(|s| s.split_whitespace().next())
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| panic!("no error in {out:?}"));
    assert!(error < 1e-3, "{out}");
}

#[test]
fn a_controller_of_ones_own_runs_under_sim_run_and_replay() {
    let dir = std::env::temp_dir().join(format!("own-controller-{}", std::process::id()));
    let out = run("own_controller", &[dir.to_str().expect("a UTF-8 temp dir")]);
    for stage in ["sim:", "run:", "replay:"] {
        assert!(out.contains(stage), "{out}");
    }
    assert!(out.contains("bit for bit"), "{out}");
    assert!(!out.contains(" 0 commands"), "{out}");
    let _ = std::fs::remove_dir_all(&dir);
}
