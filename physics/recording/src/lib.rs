//! The flight recording of a run, `recording.mcap`: what each controller saw and answered on
//! every tick, what physics applied, the true state, and the topics Foxglove shows; the black
//! box that keeps only the seconds around each fault; and reading it back for replay. The
//! layout of every topic is in `docs/RECORDING.md`.
//!
//! No process, IPC or clock code: the physics process runs the [`FlightRecorder`] on its
//! recorder thread, `sim` runs it inline, and the orchestrator's replay reads what it wrote.

pub mod attach;
pub mod blackbox;
pub mod crc;
pub mod csv;
pub mod flight;
pub mod foxglove;
mod mode;
pub mod reader;
pub mod schema;
pub mod wire;

pub use attach::{attach, AttachError};
pub use crc::{check_checksums, Checksums};
pub use csv::{read_thinned, CsvError, CsvStream, ReadCsvError};
pub use flight::{FlightError, FlightRecorder, Observed, RecordMode, RecordingStats, Trigger};
pub use reader::{ReadError, Recorded, Recording};

/// The recording's file name in a run's folder.
pub const RECORDING_FILE: &str = "recording.mcap";
