//! The orchestrator binary as a user runs it.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_orchestrator"))
}

fn scenarios() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios")
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("orchestrator-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn text(o: &[u8]) -> String {
    String::from_utf8_lossy(o).into_owned()
}

fn check_outputs(dir: &Path) -> serde_json::Value {
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("report.json")).unwrap()).unwrap();
    for key in [
        "scenario",
        "duration_s",
        "dt_s",
        "rigidity_maintenance",
        "references",
        "final",
        "max_formation_error",
        "min_log10_det_bff",
        "rigidity_lost_intervals",
        "reference_link_breaks",
        "max_reference_distance",
        "mode_switches",
        "qp",
    ] {
        assert!(report.get(key).is_some(), "report.json lacks {key}");
    }
    for key in ["formation_error_mean", "bearing_error_mean"] {
        assert!(report["final"][key].is_number());
    }
    for key in ["solves", "active", "degenerate"] {
        assert!(report["qp"][key].is_u64());
    }
    for png in ["trajectories.png", "errors.png"] {
        let bytes = std::fs::read(dir.join(png)).unwrap();
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "{png} is not a PNG");
    }
    report
}

#[test]
fn sim_writes_a_consistent_report_time_series_and_plots() {
    let dir = scratch("sim");
    let out: Output = bin()
        .args([
            "sim",
            scenarios().join("paper-case-iii.toml").to_str().unwrap(),
            "--out",
        ])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", text(&out.stderr));
    let stdout = text(&out.stdout);
    assert!(
        stdout.contains("paper-case-iii") && stdout.contains("min log10|det B_ff|"),
        "{stdout}"
    );
    let report = check_outputs(&dir);
    assert_eq!(report["scenario"], "paper-case-iii");
    assert_eq!(report["references"]["7"], serde_json::json!([3, 4]));
    assert_eq!(report["dt_s"], 0.001);
    assert_eq!(report["reference_link_breaks"].as_array().unwrap().len(), 0);

    let csv = std::fs::read_to_string(dir.join("timeseries.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(
        &header[..5],
        [
            "t",
            "formation_error_mean",
            "bearing_error_mean",
            "log10_det_bff",
            "lambda_min_bff"
        ]
    );
    assert_eq!(header.len(), 5 + 2 * 8 + 6);
    assert!(header.contains(&"x_7") && header.contains(&"mode_8") && !header.contains(&"mode_1"));
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 3001, "30 s every 10 ms, plus the final state");
    assert!(rows.iter().all(|r| r.len() == header.len()));
    let last = rows.last().unwrap();
    assert_eq!(last[0], 30.0);
    assert_eq!(
        last[1],
        report["final"]["formation_error_mean"].as_f64().unwrap()
    );
    // Mode switches in the report match the mode column's changes at 10 ms resolution or more.
    let m7 = header.iter().position(|h| *h == "mode_7").unwrap();
    let column_switches = rows.windows(2).filter(|w| w[0][m7] != w[1][m7]).count() as u64;
    assert!(column_switches <= report["mode_switches"]["7"].as_u64().unwrap());
    assert!(column_switches > 0);

    // The file reads back through its one type, losslessly.
    let typed = orchestrator::contract::report::RunReport::read(&dir.join("report.json")).unwrap();
    assert_eq!(
        typed.schema_version,
        orchestrator::contract::report::REPORT_SCHEMA_VERSION
    );
    assert_eq!(serde_json::to_value(&typed).unwrap(), report);
    assert!(typed.runtime.is_none(), "sim has no runtime section");
    assert_eq!(typed.final_errors.formation_error_mean, last[1]);
}

#[test]
fn without_arguments_it_simulates_the_embedded_case_iii() {
    let dir = scratch("default");
    let out = bin().current_dir(&dir).output().unwrap();
    assert!(out.status.success(), "{}", text(&out.stderr));
    let report = check_outputs(&dir.join("out/paper-case-iii"));
    assert_eq!(report["rigidity_maintenance"], true);
}

#[test]
fn an_invalid_scenario_is_refused_with_field_value_and_rule() {
    let dir = scratch("invalid");
    let good = std::fs::read_to_string(scenarios().join("paper-case-iii.toml")).unwrap();
    let bad = good
        .replace("kappa2 = 2.5", "kappa2 = 1.5")
        .replace("lambda = 1.9", "lambda = -1.9");
    let path = dir.join("bad.toml");
    std::fs::write(&path, bad).unwrap();
    let out = bin()
        .arg("sim")
        .arg(&path)
        .arg("--out")
        .arg(dir.join("o"))
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = text(&out.stderr);
    assert!(
        err.contains("gains.kappa2 = 1.5: must be > 1 + kappa1 / 2 = 1.75"),
        "{err}"
    );
    assert!(err.contains("sensing.lambda = -1.9"), "{err}");
    assert!(!dir.join("o/report.json").exists());
}

#[test]
fn a_parse_error_gives_the_line_and_a_missing_file_its_path() {
    let dir = scratch("parse");
    let path = dir.join("typo.toml");
    std::fs::write(
        &path,
        "name = \"x\"\n[simulation]\ndt = 0.001\nduration = \"long\"\n",
    )
    .unwrap();
    let err = text(&bin().arg("validate").arg(&path).output().unwrap().stderr);
    assert!(err.contains("line 4") && err.contains("duration"), "{err}");
    let err = text(
        &bin()
            .args(["sim", "/no/such/scenario.toml"])
            .output()
            .unwrap()
            .stderr,
    );
    assert!(err.contains("/no/such/scenario.toml"), "{err}");
}

#[test]
fn validate_prints_the_reference_assignment() {
    let out = bin()
        .arg("validate")
        .arg(scenarios().join("paper-case-ii.toml"))
        .output()
        .unwrap();
    assert!(out.status.success());
    let stdout = text(&out.stdout);
    assert!(
        stdout.contains("agent   7 follower  level 2  references 3 and 4"),
        "{stdout}"
    );
}
