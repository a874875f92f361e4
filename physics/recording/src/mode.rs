//! What `--record` asks for, and how the recording went.

use serde::{Deserialize, Serialize};
use std::path::PathBuf;
use std::str::FromStr;

/// What `--record` asks for.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "mode", rename_all = "kebab-case")]
pub enum RecordMode {
    /// Every tick.
    Full,
    /// Only the `window_s` seconds before and after each fault, and the last `window_s`.
    Blackbox { window_s: f64 },
}

impl FromStr for RecordMode {
    type Err = String;

    /// `full`, `blackbox` (10 s) or `blackbox=<N>s` / `blackbox=<N>ms`.
    fn from_str(s: &str) -> Result<RecordMode, String> {
        let rule = "expected `full`, `blackbox` or `blackbox=<seconds>s` (e.g. blackbox=10s)";
        match s {
            "full" => return Ok(RecordMode::Full),
            "blackbox" => return Ok(RecordMode::Blackbox { window_s: 10.0 }),
            _ => {}
        }
        let Some(window) = s.strip_prefix("blackbox=") else {
            return Err(format!("--record {s:?}: {rule}"));
        };
        let (number, scale) = if let Some(ms) = window.strip_suffix("ms") {
            (ms, 1e-3)
        } else if let Some(sec) = window.strip_suffix('s') {
            (sec, 1.0)
        } else {
            return Err(format!("--record {s:?}: the window needs a unit; {rule}"));
        };
        match number.parse::<f64>() {
            Ok(v) if v.is_finite() && v > 0.0 && v * scale <= 3600.0 => Ok(RecordMode::Blackbox {
                window_s: v * scale,
            }),
            _ => Err(format!(
                "--record {s:?}: the window must be a positive number of seconds up to 3600; {rule}"
            )),
        }
    }
}

impl std::fmt::Display for RecordMode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RecordMode::Full => write!(f, "full"),
            RecordMode::Blackbox { window_s } => write!(f, "blackbox={window_s}s"),
        }
    }
}

/// A fault that opened or extended a black-box window (also written as a `foxglove.Log`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Trigger {
    pub tick: u64,
    pub t: f64,
    pub reason: String,
}

/// How the recording went: in `report.json` and the recording's own metadata.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct RecordingStats {
    pub path: PathBuf,
    pub mode: String,
    /// Ticks written to the file.
    pub ticks_recorded: u64,
    /// Ticks the recorder never saw: frames dropped before it because its pool was empty (a
    /// slow disk or a busy core in real time). 0 means every tick is in the file (or, for a
    /// black box, was in the ring).
    pub ticks_missing: u64,
    /// Commands received that a frame had no room for.
    pub commands_not_recorded: u64,
    pub messages: u64,
    /// Bytes of the file.
    pub bytes: u64,
    /// Black-box windows written (faults inside a window extend it).
    pub windows: u64,
    /// Faults seen (the first ones are in `triggers`).
    pub faults: u64,
    pub triggers: Vec<Trigger>,
    /// The file was closed with its summary and footer.
    pub complete: bool,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn record_flags_parse_and_bad_ones_name_the_rule() {
        assert_eq!("full".parse(), Ok(RecordMode::Full));
        assert_eq!(
            "blackbox".parse(),
            Ok(RecordMode::Blackbox { window_s: 10.0 })
        );
        assert_eq!(
            "blackbox=500ms".parse(),
            Ok(RecordMode::Blackbox { window_s: 0.5 })
        );
        assert_eq!(
            "blackbox=2s".parse::<RecordMode>().unwrap().to_string(),
            "blackbox=2s"
        );
        for bad in [
            "blackbox=0s",
            "blackbox=-1s",
            "blackbox=10",
            "everything",
            "blackbox=nans",
        ] {
            let e = bad.parse::<RecordMode>().unwrap_err();
            assert!(e.contains(bad) && e.contains("expected"), "{e}");
        }
    }
}
