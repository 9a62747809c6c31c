//! What can stop a replay or a plot before it compares anything. Every
//! message names the recording.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    #[error("{0}")]
    Record(#[from] record::RecordError),
    #[error("{path}: {what}")]
    Recording { path: PathBuf, what: String },
    #[error("{path}: the attached config.toml does not load: {source}")]
    Config {
        path: PathBuf,
        source: Box<config::ConfigError>,
    },
    #[error("{0}")]
    Device(String),
    #[error("{path}: {0}", path = .1.display())]
    Report(Box<report::ReportError>, PathBuf),
}
