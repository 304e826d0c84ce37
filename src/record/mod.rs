//! Run folders: everything a `sim` or `run` leaves behind — the resolved config, `ticks.csv`,
//! `trust.csv`, `events.jsonl`, `summary.json`, the raw inputs for replay, and PNG plots.
//! The formats are documented in README.md ("Record format") and pinned by tests.

pub mod csv;
pub mod fwlog;
pub mod inputs;
pub mod mcap;
pub mod outcome;
pub mod plot;
pub mod resolved;
pub mod run;
pub mod summary;

pub use csv::{
    EventsWriter, TickRow, TicksWriter, TrustRow, TrustWriter, TICKS_HEADER, TRUST_HEADER,
};

use std::path::{Path, PathBuf};

/// Errors while writing a run folder.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// A file in the run folder could not be created or written.
    #[error("{path}: {error}")]
    Io {
        /// The file concerned.
        path: PathBuf,
        /// The underlying error (in the message, so not also a `source`).
        error: std::io::Error,
    },
    /// A plot could not be drawn.
    #[error("plot {path}: {reason}")]
    Plot {
        /// The PNG concerned.
        path: PathBuf,
        /// What went wrong.
        reason: String,
    },
    /// JSON encoding failed.
    #[error("{path}: {error}")]
    Json {
        /// The file concerned.
        path: PathBuf,
        /// The underlying error (in the message, so not also a `source`).
        error: serde_json::Error,
    },
}

impl RecordError {
    pub(crate) fn io(path: &Path, source: std::io::Error) -> Self {
        RecordError::Io {
            path: path.to_path_buf(),
            error: source,
        }
    }
}

/// Create `dir` (and parents) for a run folder.
pub fn create_run_dir(dir: &Path) -> Result<(), RecordError> {
    std::fs::create_dir_all(dir).map_err(|e| RecordError::io(dir, e))
}

/// Write `value` as pretty JSON to `path`.
pub fn write_json<T: serde::Serialize>(path: &Path, value: &T) -> Result<(), RecordError> {
    let text = serde_json::to_string_pretty(value).map_err(|e| RecordError::Json {
        path: path.to_path_buf(),
        error: e,
    })?;
    std::fs::write(path, text + "\n").map_err(|e| RecordError::io(path, e))
}
