//! The flight recording end to end: `recording.mcap` of real runs read back with the crate's
//! reader, replayed bit for bit, refused when cut short, and the black box's windows. Every
//! test holds [`serial`]: the real-time run, which must record every frame, does not share the
//! two cores with another test's simulation.

use integration_tests::{case_iii, run, run_swarm, scratch, serial, stderr, Isolated, QUIET};
use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;
use swarm_model::messages::Mode;
use swarm_recording::{Recorded, Recording};

/// `orchestrator sim` of `scenario` into `out`, recorded with `record`.
fn sim_recorded(scenario: &Path, out: &Path, record: &str) {
    let o = run(&[
        "sim",
        scenario.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--record",
        record,
        "--quiet",
        "--no-plots",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
}

fn replay(out: &Path, extra: &[&str]) -> std::process::Output {
    let mut args = vec!["replay", out.to_str().unwrap()];
    args.extend(extra);
    run(&args)
}

fn stdout(o: &std::process::Output) -> String {
    String::from_utf8_lossy(&o.stdout).to_string()
}

/// Every decoded message of the recording in `out`.
fn messages(out: &Path) -> Vec<Recorded> {
    let r = Recording::open(&out.join("recording.mcap")).unwrap();
    r.messages().unwrap().map(|m| m.unwrap().message).collect()
}

fn ticks_of(messages: &[Recorded]) -> Vec<u64> {
    messages
        .iter()
        .filter_map(|m| match m {
            Recorded::Tick(t) => Some(t.tick),
            _ => None,
        })
        .collect()
}

/// Consecutive ticks as `[first, last]` ranges, for messages a person can read.
fn runs(ticks: &[u64]) -> Vec<[u64; 2]> {
    let mut out: Vec<[u64; 2]> = Vec::new();
    for &t in ticks {
        match out.last_mut() {
            Some(r) if r[1] + 1 == t => r[1] = t,
            _ => out.push([t, t]),
        }
    }
    out
}

#[test]
fn real_time_and_lockstep_runs_are_recorded_without_loss_and_replay_bit_for_bit() {
    let iso = Isolated::new("recording-runtime");
    let scenario = case_iii(&iso.dir, 3.0);
    for mode in ["realtime", "lockstep"] {
        let out = iso.dir.join(mode);
        let flags = [QUIET.as_slice(), &["--mode", mode, "--record", "full"]].concat();
        let o = run_swarm(&scenario, &out, &flags);
        assert!(o.status.success(), "{mode}: {}", stderr(&o));
        iso.assert_no_files_left();
        let report = integration_tests::json(&out.join("report.json"));
        let rec = &report["recording"];
        assert_eq!(rec["complete"], true, "{mode}: {rec}");
        assert_eq!(
            rec["ticks_missing"], 0,
            "{mode}: no frame dropped at 8 agents, 1 kHz: {rec}"
        );
        assert_eq!(rec["ticks_recorded"], 3001);

        let o = replay(&out, &["--world"]);
        let text = stdout(&o);
        assert!(o.status.success(), "{mode}: {text}{}", stderr(&o));
        assert!(text.starts_with("identical world: 300 states"), "{text}");
        // A real-time run misses ticks; the replay steps the controllers exactly on what they
        // answered, misses included. In lockstep every agent answers every tick.
        let commands = messages(&out)
            .iter()
            .filter(|m| matches!(m, Recorded::Command(_)))
            .count();
        if mode == "lockstep" {
            assert_eq!(commands, 8 * 3000);
        }
        let expected = format!("\nidentical: {commands} commands of 8 agent(s)");
        assert!(text.contains(&expected), "{mode}: {expected} in {text}");
        // With report.json attached, every checksum is computed and holds, and the file's own
        // account of its recording is the final one.
        let file = out.join("recording.mcap");
        let sums = swarm_recording::check_checksums(&file).unwrap();
        assert!(sums.data_section != 0 && sums.summary != 0, "{sums:?}");
        let recording = swarm_recording::Recording::open(&file).unwrap();
        let meta = recording.metadata("recording").unwrap();
        let stats: serde_json::Value = serde_json::from_str(&meta["stats"]).unwrap();
        assert_eq!(stats["complete"], true, "{stats}");
        assert!(stats.get("bytes").is_none(), "{stats}");
        assert_eq!(stats["ticks_recorded"], 3001, "{stats}");
    }
}

#[test]
fn a_run_in_space_replays_bit_for_bit_world_included() {
    let _alone = serial();
    let dir = scratch("recording-space");
    let scenario = dir.join("aerial.toml");
    let text = integration_tests::with_duration("aerial-case-iii.toml", 2.0);
    std::fs::write(&scenario, text).unwrap();
    let out = dir.join("sim");
    sim_recorded(&scenario, &out, "full");
    let o = replay(&out, &["--world"]);
    let text = stdout(&o);
    assert!(o.status.success(), "{text}{}", stderr(&o));
    assert!(text.starts_with("identical world: 200 states"), "{text}");
    assert!(
        text.contains("\nidentical: 16000 commands of 8 agent(s)"),
        "{text}"
    );
    // The recorded states are in space: the formation's heights differ.
    let heights: BTreeSet<i64> = messages(&out)
        .iter()
        .filter_map(|m| match m {
            Recorded::State(s) => Some(
                s.bodies
                    .iter()
                    .map(|(_, b)| (b.position().z * 100.0).round() as i64)
                    .collect::<Vec<_>>(),
            ),
            _ => None,
        })
        .flatten()
        .collect();
    assert!(heights.len() > 3, "{heights:?}");
}

#[test]
fn every_tick_of_every_agent_is_in_the_recording_exactly_once() {
    let _alone = serial();
    let dir = scratch("recording-every-tick");
    let scenario = case_iii(&dir, 2.0);
    let out = dir.join("sim");
    sim_recorded(&scenario, &out, "full");
    let all = messages(&out);
    let steps = 2000u64;
    let mut measured: BTreeMap<(u32, u64), u32> = BTreeMap::new();
    let mut answered: BTreeMap<u32, Vec<u64>> = BTreeMap::new();
    let mut states = Vec::new();
    for m in &all {
        match m {
            Recorded::Measurement(m) => *measured.entry((m.agent_id, m.tick)).or_default() += 1,
            Recorded::Command(c) => {
                assert_eq!(c.verdict, Ok(()));
                assert_eq!(
                    c.command.tick, c.tick,
                    "in process every command is on time"
                );
                answered
                    .entry(c.agent_id)
                    .or_default()
                    .push(c.command.sequence);
            }
            Recorded::State(s) => states.push(s.tick),
            Recorded::Tick(_) => {}
        }
    }
    assert_eq!(ticks_of(&all), (0..steps).collect::<Vec<_>>());
    assert_eq!(measured.len() as u64, 8 * steps);
    assert!(
        measured.values().all(|&n| n == 1),
        "each (agent, tick) once"
    );
    assert_eq!(answered.len(), 8);
    for sequences in answered.values() {
        assert_eq!(*sequences, (1..=steps).collect::<Vec<_>>());
    }
    let rows: Vec<u64> = (0..steps).step_by(10).chain([steps]).collect();
    assert_eq!(
        states, rows,
        "the state at the record period and at the end"
    );

    // The scenario and the report travel in the file.
    let r = Recording::open(&out.join("recording.mcap")).unwrap();
    let attached = String::from_utf8(r.attachment("scenario.toml").unwrap()).unwrap();
    assert_eq!(attached, std::fs::read_to_string(&scenario).unwrap());
    let report: serde_json::Value =
        serde_json::from_slice(&r.attachment("report.json").unwrap()).unwrap();
    assert_eq!(report, integration_tests::json(&out.join("report.json")));
    assert_eq!(r.metadata("run").unwrap()["run"], "sim");

    // The Foxglove topics carry Foxglove's schema names, JSON and {sec, nsec} stamps.
    let mut schemas = BTreeSet::new();
    for m in r.raw_messages().unwrap() {
        let m = m.unwrap();
        let schema = m.channel.schema.as_ref().unwrap();
        schemas.insert((
            m.channel.topic.clone(),
            schema.name.clone(),
            schema.encoding.clone(),
        ));
        if m.channel.message_encoding == "json" {
            let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
            let stamp = match schema.name.as_str() {
                "foxglove.SceneUpdate" => &v["entities"][0]["timestamp"],
                _ => &v["timestamp"],
            };
            let ns =
                stamp["sec"].as_u64().unwrap() * 1_000_000_000 + stamp["nsec"].as_u64().unwrap();
            assert_eq!(ns, m.log_time, "{}", m.channel.topic);
        }
    }
    for expected in [
        ("/foxglove/scene", "foxglove.SceneUpdate", "jsonschema"),
        ("/foxglove/agent/7/state", "swarm.AgentState", "jsonschema"),
        ("/foxglove/rigidity", "swarm.Rigidity", "jsonschema"),
        ("/swarm/measurement", "swarm/Measurement", "ros1msg"),
        ("/swarm/command", "swarm/Command", "ros1msg"),
    ] {
        let e = (
            expected.0.to_string(),
            expected.1.to_string(),
            expected.2.to_string(),
        );
        assert!(schemas.contains(&e), "{expected:?} in {schemas:?}");
    }
}

#[test]
fn a_changed_controller_parameter_diverges_at_the_first_tick_it_matters() {
    let _alone = serial();
    let dir = scratch("recording-divergence");
    let scenario = case_iii(&dir, 3.0);
    let out = dir.join("sim");
    sim_recorded(&scenario, &out, "full");
    let o = replay(&out, &[]);
    assert!(o.status.success(), "{}", stdout(&o));

    // `eta` shapes only the rigidity-critical target: it matters from agent 7's first tick in
    // rigidity mode (the disturbance pushes it there), not before.
    let first_rigid = messages(&out)
        .iter()
        .find_map(|m| match m {
            Recorded::Command(c) if c.command.diagnostics.mode == Mode::Rigidity => {
                Some((c.agent_id, c.tick))
            }
            _ => None,
        })
        .expect("a follower enters rigidity mode within 3 s");
    let text = std::fs::read_to_string(&scenario).unwrap();
    let changed = dir.join("eta.toml");
    let mut table: toml::Table = text.parse().unwrap();
    table["sensing"]["eta"] = toml::Value::Float(1.40);
    std::fs::write(&changed, toml::to_string(&table).unwrap()).unwrap();
    let o = replay(&out, &["--scenario", changed.to_str().unwrap()]);
    let text = stdout(&o);
    assert_eq!(o.status.code(), Some(1), "{text}{}", stderr(&o));
    let expected = format!(
        "diverged: command of agent {} at tick {} ",
        first_rigid.0, first_rigid.1
    );
    assert!(text.starts_with(&expected), "{expected} in {text}");
    assert!(
        text.contains("recorded ") && text.contains(", replayed "),
        "{text}"
    );

    // Only that agent: the same; another agent from the start: identical.
    let o = replay(
        &out,
        &["--scenario", changed.to_str().unwrap(), "--agent", "3"],
    );
    assert!(o.status.success(), "{}", stdout(&o));
    let o = replay(&out, &["--from", "1", "--to", "2"]);
    assert!(stdout(&o).contains("(ticks 1000..=2000)"), "{}", stdout(&o));
}

#[test]
fn a_truncated_or_foreign_recording_is_refused_naming_the_file_and_the_byte() {
    let _alone = serial();
    let dir = scratch("recording-truncated");
    let scenario = case_iii(&dir, 0.5);
    let out = dir.join("sim");
    sim_recorded(&scenario, &out, "full");
    let path = out.join("recording.mcap");
    let bytes = std::fs::read(&path).unwrap();
    for (name, cut) in [
        ("half.mcap", bytes[..bytes.len() / 2].to_vec()),
        ("no-magic.mcap", bytes[..bytes.len() - 3].to_vec()),
        ("empty.mcap", Vec::new()),
        ("text.mcap", b"t,x,y\n0,1,2\n".to_vec()),
    ] {
        let f = dir.join(name);
        std::fs::write(&f, &cut).unwrap();
        let o = replay(&f, &[]);
        let err = stderr(&o);
        assert_eq!(
            o.status.code(),
            Some(1),
            "{name}: no panic, a clear error: {err}"
        );
        assert!(
            err.contains(f.to_str().unwrap()),
            "{name}: names the file: {err}"
        );
        let clear = match name {
            "text.mcap" => err.contains("is no MCAP file"),
            _ => {
                err.contains("is cut short at byte") && err.contains("expected")
                    || err.contains("cut short")
            }
        };
        assert!(clear, "{name}: {err}");
    }
    // A flipped byte inside a compressed chunk fails the chunk's CRC: refused, not a divergence.
    let mut flipped = bytes.clone();
    let at = bytes.len() * 3 / 5;
    flipped[at] ^= 0x55;
    let f = dir.join("flipped.mcap");
    std::fs::write(&f, &flipped).unwrap();
    let o = replay(&f, &[]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("is corrupt at byte") && err.contains("CRC"),
        "{err}"
    );
    assert!(stdout(&o).is_empty(), "{}", stdout(&o));

    let err = stderr(&replay(&dir.join("half.mcap"), &[]));
    assert!(
        err.contains("needs") && err.contains("bytes but"),
        "the offset and what was expected: {err}"
    );
}

#[test]
fn the_black_box_keeps_the_windows_around_each_fault_and_nothing_else() {
    let _alone = serial();
    let dir = scratch("recording-blackbox");
    let scenario = integration_tests::shipped_path("paper-case-ii.toml");
    let out = dir.join("sim");
    sim_recorded(&scenario, &out, "blackbox=500ms");
    let report = integration_tests::json(&out.join("report.json"));
    let rec = &report["recording"];
    let faults: Vec<u64> = rec["triggers"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| t["tick"].as_u64().unwrap())
        .collect();
    assert!(!faults.is_empty(), "case (ii) loses rigidity: {rec}");
    assert!(rec["triggers"][0]["reason"]
        .as_str()
        .unwrap()
        .contains("rigidity lost"));
    // 500 ticks before each fault and 500 from it on, and the last 500 frames of the run (the
    // final state and the 499 ticks before it).
    let steps = report["ticks"].as_u64().unwrap();
    let mut expected = BTreeSet::new();
    for &k in &faults {
        expected.extend(k.saturating_sub(500)..k + 500);
    }
    expected.extend(steps - 499..steps);
    let all = messages(&out);
    let recorded: Vec<u64> = ticks_of(&all);
    let expected: Vec<u64> = expected.into_iter().collect();
    assert!(
        recorded == expected,
        "windows {:?}, expected {:?}",
        runs(&recorded),
        runs(&expected)
    );
    assert_eq!(rec["ticks_missing"], 0);

    // The states re-integrate within each window, which passes; the controllers' state before
    // a window is not recorded, so their commands cannot be replayed, and replay says so.
    let o = replay(&out, &["--world"]);
    assert_eq!(o.status.code(), Some(0), "{}{}", stdout(&o), stderr(&o));
    assert!(
        stdout(&o).starts_with("identical world: "),
        "{}",
        stdout(&o)
    );
    let err = stderr(&o);
    assert!(
        err.contains("its state is not recorded") && err.contains("the world check is the result"),
        "{err}"
    );
    // Without the world check nothing is compared: that is no pass.
    let o = replay(&out, &[]);
    assert_eq!(o.status.code(), Some(2), "{}", stdout(&o));
    assert!(stderr(&o).contains("nothing was compared"));
    // Every checksum of the file is computed and holds.
    let sums = swarm_recording::check_checksums(&out.join("recording.mcap")).unwrap();
    assert!(sums.data_section != 0 && sums.summary != 0, "{sums:?}");
}

#[test]
fn a_folder_used_again_holds_only_the_new_runs_outputs() {
    let _alone = serial();
    let dir = scratch("recording-reused-out");
    let scenario = case_iii(&dir, 1.0);
    let out = dir.join("out");
    sim_recorded(&scenario, &out, "full");
    std::fs::write(out.join("notes.txt"), "mine").unwrap();
    assert!(out.join("recording.mcap").is_file());
    let o = run(&[
        "sim",
        scenario.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    // No recording of an earlier run beside the new report for replay to mistake for its own.
    assert!(!out.join("recording.mcap").exists());
    assert!(out.join("report.json").is_file());
    assert_eq!(
        std::fs::read_to_string(out.join("notes.txt")).unwrap(),
        "mine"
    );
    let o = replay(&out, &[]);
    assert!(!o.status.success());
}
