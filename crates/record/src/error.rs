//! Errors of set-up and of the writer's IO; recording itself never fails.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    #[error("{0}")]
    Rt(#[from] rt::RtError),
    #[error("histogram {0}")]
    Histogram(String),
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: {source}")]
    Json {
        path: PathBuf,
        source: serde_json::Error,
    },
    #[error("{path}: {source}")]
    Csv { path: PathBuf, source: csv::Error },
    #[error("{path}: {reason}")]
    Recording { path: PathBuf, reason: String },
    /// A file without the MCAP magic at its start (a process killed before
    /// its recording's header reached the disk leaves one).
    #[error("{0}: not an MCAP file (no MCAP magic at the start)")]
    NotMcap(PathBuf),
    #[error("writer thread: {0}")]
    Thread(String),
}

impl RecordError {
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        RecordError::Io {
            path: path.into(),
            source,
        }
    }
}
