//! Closing a recorded run: the recording's figures go into `report.json`, and the report into
//! `recording.mcap` as an attachment, so the one file holds the scenario, every tick and how
//! the run ended.

use crate::contract::report::RunReport;
use std::path::Path;
use swarm_recording::{RecordingStats, RECORDING_FILE};
use swarm_runtime::files::FileError;

/// Why `recording.mcap` is not the whole run.
#[derive(Debug, thiserror::Error)]
enum Incomplete {
    #[error("the recorder never closed {}: it stops short (physics died or could not finish)", path.display())]
    NeverClosed { path: std::path::PathBuf },
    /// The flight recorder's own account.
    #[error("{why}")]
    Failed { why: String },
    #[error("{ticks} ticks are missing: the recorder fell behind and their frames were dropped")]
    TicksMissing { ticks: u64 },
    #[error("cannot attach report.json")]
    Attach(#[source] swarm_recording::AttachError),
}

/// Puts `stats` (what the flight recorder said; `None` when it never closed the file) into the
/// report, writes the report to `report_path` and attaches it to the recording. Whatever fails is
/// in the report's completion; only a report that cannot be written is an error.
pub fn close(
    report: &mut RunReport,
    report_path: &Path,
    out: &Path,
    stats: Option<RecordingStats>,
) -> Result<(), FileError> {
    let recording = out.join(RECORDING_FILE);
    let incomplete = match &stats {
        None => Some(Incomplete::NeverClosed {
            path: recording.clone(),
        }),
        Some(s) if !s.complete => Some(Incomplete::Failed {
            why: s.error.clone().unwrap_or_else(|| "not closed".into()),
        }),
        Some(s) if s.ticks_missing > 0 => Some(Incomplete::TicksMissing {
            ticks: s.ticks_missing,
        }),
        Some(_) => None,
    };
    if let Some(why) = incomplete {
        report.completion.failed(RECORDING_FILE, &why);
    }
    let closed = stats.as_ref().is_some_and(|s| s.complete);
    report.recording = stats;
    report.write(report_path)?;
    if !closed {
        return Ok(());
    }
    let text = serde_json::to_vec_pretty(report).unwrap_or_default();
    if let Err(e) = swarm_recording::attach(&recording, "report.json", "application/json", &text) {
        report
            .completion
            .failed(RECORDING_FILE, &Incomplete::Attach(e));
        report.write(report_path)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::contract::ending::RunKind;
    use swarm_model::Scenario;
    use swarm_world::RunSummary;

    #[test]
    fn a_recording_with_missing_ticks_makes_the_run_incomplete() {
        let dir = std::env::temp_dir().join(format!("recorded-close-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let s = Scenario::from_toml(swarm_model::DEFAULT_SCENARIO, "t").unwrap();
        let summary = RunSummary {
            ticks: s.steps(),
            ..RunSummary::default()
        };
        let mut report = RunReport::new(&s, &summary, RunKind::Sim, 0.0);
        assert!(report.completion.complete);
        let stats = RecordingStats {
            complete: true,
            ticks_missing: 7,
            ..RecordingStats::default()
        };
        close(&mut report, &dir.join("report.json"), &dir, Some(stats)).unwrap();
        assert!(!report.completion.complete);
        let e = &report.completion.failed_outputs[0];
        assert_eq!(e.file, RECORDING_FILE);
        assert!(e.error.contains("7 ticks are missing"), "{}", e.error);
        let on_disk = RunReport::read(&dir.join("report.json")).unwrap();
        assert_eq!(on_disk.recording.unwrap().ticks_missing, 7);

        let mut report = RunReport::new(&s, &summary, RunKind::Sim, 0.0);
        close(&mut report, &dir.join("report.json"), &dir, None).unwrap();
        assert!(report.completion.failed_outputs[0]
            .error
            .contains("never closed"));
    }
}
