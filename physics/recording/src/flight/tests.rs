//! The flight recorder on frames made by hand: gaps, the black box's end, attachments.

use super::*;
use crate::reader::{Recorded, Recording};
use swarm_model::Vec3;

fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("swarm-recording-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

/// Frames of ticks `0..n` but `missing`, as a recorder thread that lost them would see.
fn record(path: &Path, mode: RecordMode, n: u64, missing: std::ops::Range<u64>) -> RecordingStats {
    let scenario = Scenario::from_toml(swarm_model::DEFAULT_SCENARIO, "t").unwrap();
    let mut flight =
        FlightRecorder::create(path, &scenario, swarm_model::DEFAULT_SCENARIO, mode, "test")
            .unwrap();
    let mut frame = Frame::new(scenario.agents.len());
    frame.bodies = World::new(&scenario).bodies().to_vec();
    for tick in (0..n).filter(|t| !missing.contains(t)) {
        frame.tick = tick;
        frame.time = tick as f64 * scenario.simulation.dt;
        flight.observe(&frame, Observed::default());
    }
    let (stats, error) = flight.finish();
    assert!(error.is_none());
    stats
}

#[test]
fn frames_that_never_reached_the_recorder_are_counted_not_hidden() {
    let path = temp("gap.mcap");
    let stats = record(&path, RecordMode::Full, 100, 40..50);
    assert_eq!(stats.ticks_missing, 10);
    assert_eq!(stats.ticks_recorded, 90);
    assert!(stats.complete);
    let ticks = Recording::open(&path)
        .unwrap()
        .messages()
        .unwrap()
        .filter(|m| matches!(m.as_ref().unwrap().message, Recorded::Tick(_)))
        .count();
    assert_eq!(ticks, 90);
}

#[test]
fn a_black_box_without_faults_keeps_only_the_end() {
    let path = temp("quiet.mcap");
    let stats = record(&path, RecordMode::Blackbox { window_s: 0.02 }, 1000, 0..0);
    assert_eq!(stats.faults, 0);
    assert_eq!(stats.ticks_recorded, 20, "the last 20 ms at 1 kHz");
    assert_eq!(stats.windows, 1);
}

#[test]
fn a_second_attachment_of_the_same_name_is_refused_and_the_file_kept() {
    let path = temp("attach.mcap");
    record(&path, RecordMode::Full, 10, 0..0);
    crate::attach(&path, "report.json", "application/json", b"{}").unwrap();
    let before = std::fs::read(&path).unwrap();
    let e = crate::attach(&path, "report.json", "application/json", b"{}").unwrap_err();
    assert!(e.to_string().contains("already has an attachment"), "{e}");
    assert_eq!(std::fs::read(&path).unwrap(), before);
    let r = Recording::open(&path).unwrap();
    assert_eq!(r.attachment("report.json").unwrap(), b"{}");
    assert_eq!(r.attachment_names().count(), 2);
}

#[test]
fn a_footer_pointing_outside_the_file_is_refused_not_followed() {
    let path = temp("footer.mcap");
    record(&path, RecordMode::Full, 10, 0..0);
    let mut bytes = std::fs::read(&path).unwrap();
    let n = bytes.len();
    // Footer body: summary start, summary offset start, CRC; then the 8-byte magic.
    for (field, at) in [
        ("summary offsets", n - 8 - 4 - 8),
        ("summary", n - 8 - 4 - 16),
    ] {
        let mut bad = bytes.clone();
        bad[at..at + 8].copy_from_slice(&u64::MAX.to_le_bytes());
        std::fs::write(&path, &bad).unwrap();
        let e = Recording::open(&path).err().map(|e| e.to_string());
        assert!(e.is_some(), "{field}: a corrupt footer must be refused");
    }
    bytes.truncate(n - 3);
    std::fs::write(&path, &bytes).unwrap();
    assert!(Recording::open(&path).is_err());
}

#[test]
fn a_broken_radius_is_logged_once_when_it_begins_and_triggers_the_black_box() {
    let text = format!(
        "{}\n[safety]\nagent_radius = 0.05\nbraking_accel = 0.5\n",
        swarm_model::DEFAULT_SCENARIO
    );
    let scenario = Scenario::from_toml(&text, "t").unwrap();
    let path = temp("breach.mcap");
    let mode = RecordMode::Blackbox { window_s: 0.01 };
    let mut flight = FlightRecorder::create(&path, &scenario, &text, mode, "test").unwrap();
    let mut recorder = Recorder::new(&scenario);
    let mut frame = Frame::new(scenario.agents.len());
    frame.bodies = World::new(&scenario).bodies().to_vec();
    let start: Vec<Vec3> = frame.bodies.iter().map(|b| b.position()).collect();
    let range = swarm_model::SensingRange::new(scenario.sensing.lambda);
    // Agent 2 flies onto leader 1 and back out: inside 0.1 m on ticks 40-59 only.
    for tick in 0..100u64 {
        frame.tick = tick;
        frame.time = tick as f64 * scenario.simulation.dt;
        frame.positions = start.clone();
        let inside = (40..60).contains(&tick);
        let offset = if inside { 0.05 } else { 0.5 };
        frame.positions[1] = start[0] + Vec3::new(offset, 0.0, 0.0);
        frame.edges = range.edges(&frame.positions);
        recorder.observe(&frame);
        flight.observe(&frame, Observed::of(&recorder));
    }
    let (stats, error) = flight.finish();
    assert!(error.is_none());
    assert_eq!(stats.faults, 1, "{:?}", stats.triggers);
    let trigger = &stats.triggers[0];
    assert_eq!(trigger.tick, 40, "{:?}", stats.triggers);
    assert!(
        trigger
            .reason
            .contains("agents 1 and 2 0.0500 m apart, inside two radii (0.1 m)"),
        "{}",
        trigger.reason
    );
}
