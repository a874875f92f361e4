//! The CI soak: 60 s of an 8-agent generated swarm over processes in real time, with the
//! rigidity and memory checks on. No latency limits: CI machines are noisy, and one in a
//! stall coasts more ticks than a real-time run may (`--max-coasted-pct 100` keeps the run for
//! what a soak checks: memory, files, rigidity, the streamed outputs).

use integration_tests::{iceoryx2_files, json, orchestrator, scratch};

#[test]
fn a_60_s_soak_of_a_generated_8_agent_swarm_stays_rigid_and_does_not_grow() {
    let before = iceoryx2_files();
    let dir = scratch("soak");
    let scenario = dir.join("swarm-8.toml");
    let g = orchestrator()
        .args(["generate", "--agents", "8", "--seed", "3", "--out"])
        .arg(&scenario)
        .output()
        .unwrap();
    assert!(g.status.success(), "{}", String::from_utf8_lossy(&g.stderr));
    let out = dir.join("out");
    let o = orchestrator()
        .arg("soak")
        .arg(&scenario)
        .args([
            "--duration",
            "60s",
            "--require-rigid",
            "--max-rss-growth-pct",
            "10",
            "--max-coasted-pct",
            "100",
            "--no-plots",
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{err}\n{text}");
    assert!(text.contains("soak passed"), "{text}");
    let lines = err
        .lines()
        .filter(|l| l.starts_with("t ") && l.contains("rss physics"))
        .count();
    assert!(lines >= 5, "a status line every 10 s: {err}");

    let soak = json(&out.join("soak.json"));
    let typed = orchestrator::runner::soak::SoakReport::read(&out.join("soak.json")).unwrap();
    assert_eq!(
        serde_json::to_value(&typed).unwrap(),
        soak,
        "soak.json reads back losslessly"
    );
    assert!(typed.passed && typed.realtime.is_some());
    assert_eq!(soak["passed"], true, "{soak}");
    assert_eq!(soak["ticks"], 60_000);
    assert!(soak["samples"].as_array().unwrap().len() >= 5);
    let processes = soak["processes"].as_array().unwrap();
    assert_eq!(processes.len(), 9, "physics and 8 agent processes");
    for p in processes {
        assert!(p["first_rss_kib"].as_u64().unwrap() > 0, "{p}");
        assert!(p["rss_growth_pct"].as_f64().unwrap() <= 10.0, "{p}");
        assert_eq!(
            p["first_open_files"].as_u64().unwrap(),
            p["last_open_files"].as_u64().unwrap(),
            "{p}"
        );
    }
    assert_eq!(
        soak["shared_memory_files"]["left_by_the_run"]
            .as_array()
            .unwrap()
            .len(),
        0
    );
    assert!(soak["rigidity_lost_intervals"]
        .as_array()
        .unwrap()
        .is_empty());

    // One interval-log entry per histogram per 10 s, after the log's header.
    let hlog = std::fs::read_to_string(out.join("latency-intervals.hlog")).unwrap();
    let entries = hlog.lines().filter(|l| l.starts_with("Tag=")).count();
    assert_eq!(entries, 2 * 6, "{hlog}");
    assert!(hlog.lines().any(|l| l.starts_with("#[StartTime:")));
    let rows = std::fs::read_to_string(out.join("timeseries.csv"))
        .unwrap()
        .lines()
        .count();
    assert_eq!(rows, 1 + 6000 + 1, "the streamed time series has every row");
    assert_eq!(iceoryx2_files(), before);
}
