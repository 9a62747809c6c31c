//! One error type for the crate; every variant names the file it concerns.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    #[error("{path}: {source}", path = .path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// Telemetry CSV (the message names the file).
    #[error("{0}")]
    Results(#[from] results::ResultsError),
    #[error("{path}: JSON: {source}", path = .path.display())]
    Json {
        path: PathBuf,
        #[source]
        source: serde_json::Error,
    },
    /// Drawing failed inside plotters (its error types are generic over the
    /// backend, so they are kept as text).
    #[error("{path}: plot: {message}", path = .path.display())]
    Plot { path: PathBuf, message: String },
    /// The caller's input cannot produce this file (e.g. mismatched lengths).
    #[error("{path}: {message}", path = .path.display())]
    Invalid { path: PathBuf, message: String },
}

impl ReportError {
    pub(crate) fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Self::Io {
            path: path.into(),
            source,
        }
    }

    pub(crate) fn invalid(path: impl Into<PathBuf>, message: impl Into<String>) -> Self {
        Self::Invalid {
            path: path.into(),
            message: message.into(),
        }
    }
}
