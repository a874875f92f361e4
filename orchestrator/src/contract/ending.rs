//! How a run ended, what kind of run it was and where its figures come from: values in the
//! code, the same words in `report.json` as ever.

use serde::{Deserialize, Deserializer, Serialize, Serializer};
use std::fmt;

/// What produced a report.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RunKind {
    /// The in-process simulator.
    Sim,
    /// Processes at the scenario's rate.
    RunRealtime,
    /// Processes, physics waiting for every command.
    RunLockstep,
}

impl RunKind {
    /// The word `report.json` and the recording's metadata use.
    pub fn name(self) -> &'static str {
        match self {
            RunKind::Sim => "sim",
            RunKind::RunRealtime => "run-realtime",
            RunKind::RunLockstep => "run-lockstep",
        }
    }
}

/// Where a report's figures come from.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SummarySource {
    /// The recorder, from every tick.
    #[default]
    Recorder,
    /// Rebuilt from the streamed time series after physics died: at the record period's
    /// resolution.
    Timeseries,
}

/// How a run ended. Written as the sentence it has always been in `report.json`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum RunEnding {
    Completed,
    /// Ctrl-C, SIGTERM or SIGHUP to the orchestrator.
    StoppedByRequest,
    /// Physics was stopped by a signal the orchestrator did not send.
    StoppedFromOutside,
    StartupFailed,
    /// Physics recorded no tick for `silent_s` seconds and was killed.
    PhysicsHung {
        silent_s: u64,
    },
    /// Physics exited on its own; `status` says how (`killed by signal 9`, `exit code 1`).
    PhysicsDied {
        status: String,
    },
}

const STOPPED_BY_REQUEST: &str = "stopped by request";
const STOPPED_FROM_OUTSIDE: &str = "physics stopped by a signal from outside the orchestrator";
const STARTUP_FAILED: &str = "start-up failed";

impl fmt::Display for RunEnding {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            RunEnding::Completed => f.write_str("completed"),
            RunEnding::StoppedByRequest => f.write_str(STOPPED_BY_REQUEST),
            RunEnding::StoppedFromOutside => f.write_str(STOPPED_FROM_OUTSIDE),
            RunEnding::StartupFailed => f.write_str(STARTUP_FAILED),
            RunEnding::PhysicsHung { silent_s } => write!(
                f,
                "physics hung (no tick recorded for {silent_s} s) and was killed"
            ),
            RunEnding::PhysicsDied { status } => write!(f, "physics died ({status})"),
        }
    }
}

impl RunEnding {
    /// Reads the sentence back; `None` for one this build does not write.
    pub fn parse(text: &str) -> Option<RunEnding> {
        Some(match text {
            "completed" => RunEnding::Completed,
            STOPPED_BY_REQUEST => RunEnding::StoppedByRequest,
            STOPPED_FROM_OUTSIDE => RunEnding::StoppedFromOutside,
            STARTUP_FAILED => RunEnding::StartupFailed,
            _ => {
                if let Some(s) = text
                    .strip_prefix("physics hung (no tick recorded for ")
                    .and_then(|r| r.strip_suffix(" s) and was killed"))
                {
                    RunEnding::PhysicsHung {
                        silent_s: s.parse().ok()?,
                    }
                } else {
                    let status = text.strip_prefix("physics died (")?.strip_suffix(')')?;
                    RunEnding::PhysicsDied {
                        status: status.to_string(),
                    }
                }
            }
        })
    }
}

impl Serialize for RunEnding {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

impl<'de> Deserialize<'de> for RunEnding {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let text = String::deserialize(d)?;
        RunEnding::parse(&text)
            .ok_or_else(|| serde::de::Error::custom(format!("unknown run ending {text:?}")))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_ending_reads_back_as_itself_from_the_words_reports_have_always_had() {
        let endings = [
            (RunEnding::Completed, "completed"),
            (RunEnding::StoppedByRequest, "stopped by request"),
            (
                RunEnding::StoppedFromOutside,
                "physics stopped by a signal from outside the orchestrator",
            ),
            (RunEnding::StartupFailed, "start-up failed"),
            (
                RunEnding::PhysicsHung { silent_s: 5 },
                "physics hung (no tick recorded for 5 s) and was killed",
            ),
            (
                RunEnding::PhysicsDied {
                    status: "killed by signal 9".into(),
                },
                "physics died (killed by signal 9)",
            ),
        ];
        for (ending, text) in endings {
            assert_eq!(ending.to_string(), text);
            let json = serde_json::to_string(&ending).unwrap();
            assert_eq!(json, format!("{text:?}"));
            assert_eq!(serde_json::from_str::<RunEnding>(&json).unwrap(), ending);
        }
        assert!(serde_json::from_str::<RunEnding>("\"exploded\"").is_err());
        assert_eq!(
            serde_json::to_string(&SummarySource::Timeseries).unwrap(),
            "\"timeseries\""
        );
        assert_eq!(
            serde_json::to_string(&RunKind::RunLockstep).unwrap(),
            "\"run-lockstep\""
        );
    }
}
