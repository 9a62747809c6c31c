//! Errors of opening, reading and merging recordings: each names its file.
//! Writing never fails a run: the recorder keeps its first error and stops.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum RecordingError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: {reason}")]
    Recording { path: PathBuf, reason: String },
    /// A file without the MCAP magic at its start (a process killed before
    /// its recording's header reached the disk leaves one).
    #[error("{0}: not an MCAP file (no MCAP magic at the start)")]
    NotMcap(PathBuf),
}

impl RecordingError {
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        RecordingError::Io {
            path: path.into(),
            source,
        }
    }
}
