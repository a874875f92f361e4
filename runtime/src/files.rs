//! The run's files: scenarios read from disk, and its JSON files (`report.json`,
//! `physics.json`, `process-<p>.json`, ...) written and read back through their serde types, with
//! errors that name the file. A file is replaced whole (written beside, then renamed), so a
//! process reading it never sees half.

use serde::de::DeserializeOwned;
use serde::Serialize;
use std::path::{Path, PathBuf};
use swarm_model::{Scenario, ScenarioError};

/// Why a JSON file of the run could not be written or read.
#[derive(Debug, thiserror::Error)]
pub enum FileError {
    #[error("cannot write {}", path.display())]
    Write {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("cannot read {}", path.display())]
    Read {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// The file does not hold what its type expects (or the value could not be encoded).
    #[error("{} does not hold a valid {what}", path.display())]
    Format {
        path: PathBuf,
        what: &'static str,
        #[source]
        source: serde_json::Error,
    },
}

/// Writes `value` as pretty JSON with a final newline. `what` names the content in errors.
pub fn write_json<T: Serialize>(
    path: &Path,
    what: &'static str,
    value: &T,
) -> Result<(), FileError> {
    write(path, what, serde_json::to_string_pretty(value))
}

/// Writes `value` as JSON on one line: for the files the processes of a run hand each other.
pub fn write_json_line<T: Serialize>(
    path: &Path,
    what: &'static str,
    value: &T,
) -> Result<(), FileError> {
    write(path, what, serde_json::to_string(value))
}

fn write(
    path: &Path,
    what: &'static str,
    text: serde_json::Result<String>,
) -> Result<(), FileError> {
    let text = text.map_err(|source| FileError::Format {
        path: path.to_path_buf(),
        what,
        source,
    })?;
    write_atomically(path, (text + "\n").as_bytes())
}

/// Writes `bytes` beside `path` (as `<name>.tmp`) and renames them over it: a reader in another
/// process sees the old file or the new one, never half of one. A failed write leaves no
/// temporary file.
pub fn write_atomically(path: &Path, bytes: &[u8]) -> Result<(), FileError> {
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    let tmp = PathBuf::from(tmp);
    std::fs::write(&tmp, bytes)
        .and_then(|()| std::fs::rename(&tmp, path))
        .map_err(|source| {
            let _ = std::fs::remove_file(&tmp);
            FileError::Write {
                path: path.to_path_buf(),
                source,
            }
        })
}

/// Disk space held for the files a run must write at its end whatever filled the disk
/// meanwhile (a recording, a time series): a file of that size, removed just before they are
/// written. Dropped, it is removed too.
#[derive(Debug)]
pub struct Reservation {
    path: PathBuf,
}

impl Reservation {
    /// Holds `bytes` in `dir` (as `.reserved-for-report`); fails when the disk cannot give them
    /// now, which a run reports before it starts.
    pub fn hold(dir: &Path, bytes: u64) -> Result<Reservation, FileError> {
        use std::io::Write;
        let path = dir.join(".reserved-for-report");
        let err = |source| FileError::Write {
            path: path.clone(),
            source,
        };
        let mut file = std::fs::File::create(&path).map_err(err)?;
        // Zeros, not a sparse length: written blocks are allocated blocks on every file system.
        let block = vec![0u8; 1 << 16];
        let mut left = bytes;
        let written = (|| {
            while left > 0 {
                let n = (left as usize).min(block.len());
                file.write_all(&block[..n])?;
                left -= n as u64;
            }
            file.sync_all()
        })();
        if let Err(source) = written {
            let _ = std::fs::remove_file(&path);
            return Err(FileError::Write { path, source });
        }
        Ok(Reservation { path })
    }

    /// Gives the space back, for the files about to be written.
    pub fn release(self) {}
}

impl Drop for Reservation {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
    }
}

/// Reads a file written by [`write_json`] or [`write_json_line`] back into its type.
pub fn read_json<T: DeserializeOwned>(path: &Path, what: &'static str) -> Result<T, FileError> {
    let text = std::fs::read_to_string(path).map_err(|source| FileError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    serde_json::from_str(&text).map_err(|source| FileError::Format {
        path: path.to_path_buf(),
        what,
        source,
    })
}

/// Reads, parses and validates a scenario file.
pub fn read_scenario(path: &Path) -> Result<Scenario, ScenarioError> {
    let text = read_scenario_text(path)?;
    Scenario::from_toml(&text, &path.display().to_string())
}

/// The scenario file the orchestrator validated in full and handed to a process of its run:
/// the hand-over copy (`.json`, [`write_scenario_handover`]) or the TOML file itself. The
/// numerical rigidity checks are not run again ([`Scenario::from_validated_toml`]).
pub fn read_validated_scenario(path: &Path) -> Result<Scenario, ScenarioError> {
    let text = read_scenario_text(path)?;
    let origin = path.display().to_string();
    if path.extension().is_some_and(|e| e == "json") {
        let file = serde_json::from_str(&text).map_err(|e| ScenarioError::HandOver {
            origin: origin.clone(),
            message: e.to_string(),
        })?;
        return Scenario::from_validated_file(file, &origin);
    }
    Scenario::from_validated_toml(&text, &origin)
}

/// Writes the scenario's TOML `text` to `path` as JSON for the processes of a run, which parse
/// it nine times faster (23 ms against 200 ms for a 10 000-agent file here). False, and nothing
/// written, when the text holds a number JSON cannot carry (an infinity, a NaN) or is not
/// TOML: the processes then read the TOML.
pub fn write_scenario_handover(text: &str, path: &Path) -> std::io::Result<bool> {
    let Ok(value) = toml::from_str::<toml::Value>(text) else {
        return Ok(false);
    };
    if !all_finite(&value) {
        return Ok(false);
    }
    let Ok(json) = serde_json::to_string(&value) else {
        return Ok(false);
    };
    std::fs::write(path, json)?;
    Ok(true)
}

fn all_finite(value: &toml::Value) -> bool {
    match value {
        toml::Value::Float(x) => x.is_finite(),
        toml::Value::Array(items) => items.iter().all(all_finite),
        toml::Value::Table(table) => table.values().all(all_finite),
        _ => true,
    }
}

fn read_scenario_text(path: &Path) -> Result<String, ScenarioError> {
    std::fs::read_to_string(path).map_err(|source| ScenarioError::Io {
        path: path.display().to_string(),
        source,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every shipped scenario read through its hand-over copy is the scenario read from its
    /// file; one with a number JSON cannot hold is handed over as the file.
    #[test]
    fn the_json_hand_over_reads_as_the_toml_file() {
        let dir = std::env::temp_dir().join(format!("handover-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let shipped = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios");
        let mut read = 0;
        for entry in std::fs::read_dir(shipped).unwrap() {
            let toml_path = entry.unwrap().path();
            let text = std::fs::read_to_string(&toml_path).unwrap();
            let json = dir.join("scenario.json");
            assert!(write_scenario_handover(&text, &json).unwrap());
            let from_json = read_validated_scenario(&json).unwrap();
            let from_toml = read_validated_scenario(&toml_path).unwrap();
            assert_eq!(format!("{from_json:?}"), format!("{from_toml:?}"));
            read += 1;
        }
        assert!(read >= 8);
        let unwritten = dir.join("inf.json");
        assert!(!write_scenario_handover("[sensing]\nlambda = inf\n", &unwritten).unwrap());
        assert!(!unwritten.exists());
        std::fs::write(&unwritten, "{\"name\": 3}").unwrap();
        let e = read_validated_scenario(&unwritten).unwrap_err();
        assert!(matches!(e, ScenarioError::HandOver { .. }), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn an_atomic_write_replaces_the_file_whole_and_leaves_no_temporary() {
        let dir = std::env::temp_dir().join(format!("atomic-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("board.bin");
        write_atomically(&path, b"first").unwrap();
        write_atomically(&path, b"second").unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), b"second");
        let names: Vec<_> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names, ["board.bin"]);
        let nowhere = dir.join("missing").join("board.bin");
        let e = write_atomically(&nowhere, b"x").unwrap_err();
        assert!(e.to_string().contains("missing"), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[derive(Debug, PartialEq, Serialize, serde::Deserialize)]
    struct Probe {
        schema_version: u32,
        ticks: u64,
    }

    #[test]
    fn a_value_reads_back_and_a_bad_file_is_named() {
        let dir = std::env::temp_dir().join(format!("files-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("probe.json");
        let probe = Probe {
            schema_version: 1,
            ticks: 7,
        };
        write_json(&path, "probe", &probe).unwrap();
        assert_eq!(read_json::<Probe>(&path, "probe").unwrap(), probe);
        std::fs::write(&path, "{\"ticks\": 1}").unwrap();
        let e = read_json::<Probe>(&path, "probe").unwrap_err();
        assert!(
            e.to_string()
                .contains("probe.json does not hold a valid probe"),
            "{e}"
        );
        let missing = read_json::<Probe>(&dir.join("none.json"), "probe").unwrap_err();
        assert!(matches!(missing, FileError::Read { .. }));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
