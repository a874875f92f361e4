//! `orchestrator sweep` end to end: each row is the `sim` of its scenario, the rows do not
//! depend on how many runs go at once, a refused value is a row, a field no scenario has
//! refuses the sweep, random draws repeat with their seed.

use integration_tests::{json, orchestrator, scratch, signal, stderr, with_duration};
use std::collections::BTreeMap;
use std::path::Path;

/// sweep.csv as rows of (column, cell); cells may be quoted and span lines.
fn read_sweep(dir: &Path) -> Vec<BTreeMap<String, String>> {
    let text = std::fs::read_to_string(dir.join("sweep.csv")).expect("sweep.csv");
    let mut records: Vec<Vec<String>> = Vec::new();
    let (mut record, mut cell, mut quoted) = (Vec::new(), String::new(), false);
    let mut chars = text.chars().peekable();
    while let Some(c) = chars.next() {
        match (c, quoted) {
            ('"', true) if chars.peek() == Some(&'"') => {
                chars.next();
                cell.push('"');
            }
            ('"', _) => quoted = !quoted,
            (',', false) => record.push(std::mem::take(&mut cell)),
            ('\n', false) => {
                record.push(std::mem::take(&mut cell));
                records.push(std::mem::take(&mut record));
            }
            (c, _) => cell.push(c),
        }
    }
    let header = records.remove(0);
    records
        .into_iter()
        .map(|r| header.iter().cloned().zip(r).collect())
        .collect()
}

/// Fails with the command's standard error unless it succeeded.
fn assert_ok(out: &std::process::Output) {
    assert!(out.status.success(), "{}", stderr(out));
}

/// `orchestrator sim` of `scenario` into `out`; its report.
fn sim_report(scenario: &Path, out: &Path) -> serde_json::Value {
    let sim = orchestrator()
        .args(["sim", "--no-plots", "-q", "--out"])
        .arg(out)
        .arg(scenario)
        .output()
        .unwrap();
    assert_ok(&sim);
    json(&out.join("report.json"))
}

fn sweep(args: &[&str], out: &Path) -> std::process::Output {
    orchestrator()
        .arg("sweep")
        .args(args)
        .arg("--out")
        .arg(out)
        .arg("-q")
        .output()
        .expect("run orchestrator sweep")
}

#[test]
fn each_row_is_the_sim_of_its_scenario() {
    let dir = scratch("sweep-equals-sim");
    let out = sweep(
        &[
            "--set",
            "sensing.eta=1.3,1.45",
            "--set",
            "simulation.duration=4",
            "--jobs",
            "2",
        ],
        &dir.join("sweep"),
    );
    assert_ok(&out);
    let rows = read_sweep(&dir.join("sweep"));
    assert_eq!(rows.len(), 2);
    assert!(dir.join("sweep/sweep.png").is_file());
    // The second run by hand: the embedded case (iii) with eta 1.45 for 4 s.
    let mut table: toml::Table = with_duration("paper-case-iii.toml", 4.0).parse().unwrap();
    table["sensing"]
        .as_table_mut()
        .unwrap()
        .insert("eta".into(), toml::Value::Float(1.45));
    let file = dir.join("eta.toml");
    std::fs::write(&file, toml::to_string(&table).unwrap()).unwrap();
    let report = sim_report(&file, &dir.join("sim"));
    let row = &rows[1];
    assert_eq!(row["sensing.eta"], "1.45");
    assert_eq!(row["status"], "ok");
    for (column, value) in [
        (
            "final.formation_error_mean",
            &report["final"]["formation_error_mean"],
        ),
        ("min_log10_det_bff", &report["min_log10_det_bff"]),
        ("qp.solves", &report["qp"]["solves"]),
        ("completion.ticks", &report["completion"]["ticks"]),
    ] {
        assert_eq!(row[column], value.to_string(), "{column}");
    }
}

#[test]
fn the_rows_do_not_depend_on_how_many_runs_go_at_once() {
    let dir = scratch("sweep-jobs");
    let args = [
        "--set",
        "seed=1..3",
        "--set",
        "generate.agents=16",
        "--set",
        "simulation.duration=3",
    ];
    let mut tables = Vec::new();
    for jobs in ["1", "3"] {
        let out = sweep(&[&args[..], &["--jobs", jobs]].concat(), &dir.join(jobs));
        assert_ok(&out);
        let mut rows = read_sweep(&dir.join(jobs));
        for r in &mut rows {
            r.remove("wall_time_s");
        }
        tables.push(rows);
    }
    assert_eq!(tables[0].len(), 3);
    assert!(tables[0].iter().all(|r| r["status"] == "ok"));
    // Different seeds, different swarms; the same seed, the same figures.
    assert_ne!(
        tables[0][0]["final.formation_error_mean"],
        tables[0][1]["final.formation_error_mean"]
    );
    assert_eq!(tables[0], tables[1]);
}

#[test]
fn a_refused_value_is_a_row_and_a_missing_field_refuses_the_sweep() {
    let dir = scratch("sweep-faults");
    let out = sweep(
        &[
            "--set",
            "sensing.eta=-1,1.4",
            "--set",
            "simulation.duration=2",
        ],
        &dir.join("refused"),
    );
    assert_ok(&out);
    let rows = read_sweep(&dir.join("refused"));
    assert_eq!(rows[0]["status"], "failed");
    assert!(
        rows[0]["error"].contains("sensing.eta = -1"),
        "{}",
        rows[0]["error"]
    );
    assert_eq!(rows[1]["status"], "ok");

    let out = sweep(&["--set", "sensing.etta=1.4"], &dir.join("typo"));
    assert!(!out.status.success());
    let message = stderr(&out);
    assert!(message.contains("unknown field `etta`"), "{message}");
    assert!(!dir.join("typo/sweep.csv").exists());

    // Random draws: in their ranges, the same with the same seed.
    let draws = [
        "--set",
        "sensing.eta=1.3:1.5:2",
        "--set",
        "simulation.duration=1..2",
    ];
    let mut seen = Vec::new();
    for k in ["a", "b"] {
        let args = [&draws[..], &["--draws", "3", "--draw-seed", "5"]].concat();
        let out = sweep(&args, &dir.join(k));
        assert_ok(&out);
        let rows = read_sweep(&dir.join(k));
        let values: Vec<(String, String)> = rows
            .iter()
            .map(|r| (r["sensing.eta"].clone(), r["simulation.duration"].clone()))
            .collect();
        for (eta, duration) in &values {
            let eta: f64 = eta.parse().unwrap();
            assert!((1.3..=1.5).contains(&eta), "{eta}");
            assert!(duration == "1" || duration == "2", "{duration}");
        }
        seen.push(values);
    }
    assert_eq!(seen[0], seen[1]);
}

#[test]
fn seeds_sweep_a_generated_file_with_its_own_flags() {
    let dir = scratch("sweep-generated-file");
    let file = dir.join("swarm.toml");
    let made = orchestrator()
        .args([
            "generate",
            "--agents",
            "12",
            "--seed",
            "3",
            "--duration-s",
            "2",
            "--out",
        ])
        .arg(&file)
        .output()
        .unwrap();
    assert_ok(&made);
    let out = orchestrator()
        .arg("sweep")
        .arg(&file)
        .args(["--set", "seed=3,4", "--out"])
        .arg(dir.join("sweep"))
        .arg("-q")
        .output()
        .unwrap();
    assert_ok(&out);
    let rows = read_sweep(&dir.join("sweep"));
    let report = sim_report(&file, &dir.join("sim"));
    // Seed 3 is the file itself; seed 4 another swarm of the same flags.
    let fe = report["final"]["formation_error_mean"].to_string();
    assert_eq!(rows[0]["final.formation_error_mean"], fe);
    assert_ne!(rows[1]["final.formation_error_mean"], fe);
    assert_eq!(
        rows[1]["completion.ticks"],
        report["completion"]["ticks"].to_string()
    );
    // A file `generate` did not write has no seed to vary.
    let hand = orchestrator()
        .args(["sweep", "--set", "seed=1,2", "-q", "--out"])
        .arg(dir.join("hand"))
        .arg(integration_tests::shipped_path("paper-case-iii.toml"))
        .output()
        .unwrap();
    assert!(!hand.status.success());
    assert!(stderr(&hand).contains("was not written by `orchestrator generate`"));
}

#[test]
fn a_signal_stops_the_sweep_between_runs_and_the_rows_done_are_written() {
    let dir = scratch("sweep-signal");
    let child = orchestrator()
        .args([
            "sweep",
            "--set",
            "sensing.eta=1.2:1.6:40",
            "--jobs",
            "1",
            "-q",
            "--out",
        ])
        .arg(dir.join("sweep"))
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(1500));
    signal(child.id(), libc::SIGINT);
    let out = child.wait_with_output().unwrap();
    let message = stderr(&out);
    assert_eq!(out.status.code(), Some(130), "{message}");
    assert!(message.contains("sweep stopped by a signal"), "{message}");
    let rows = read_sweep(&dir.join("sweep"));
    assert_eq!(rows.len(), 40);
    let not_run = rows.iter().filter(|r| r["status"] == "not run").count();
    assert!(not_run >= 1);
    assert!(rows
        .iter()
        .all(|r| r["status"] == "ok" || r["status"] == "not run"));
    // The runs done come first: one job takes them in order.
    assert!(rows[40 - not_run..]
        .iter()
        .all(|r| r["status"] == "not run"));
}
