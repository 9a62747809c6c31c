//! What can stop a replay or a plot before it compares anything. Every
//! message names the recording.

use std::path::PathBuf;

use recording::Ended;

#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    #[error("{0}")]
    Read(#[from] recording::RecordingError),
    #[error("{path}: {what}")]
    Recording { path: PathBuf, what: String },
    /// Cut short or damaged: exactness is not claimed for part of a run.
    #[error("{path}: damaged recording: {}; {} messages on {} channels could be read \
             (`mcap recover` rebuilds a file cut short)",
            .read.damage.as_deref().unwrap_or("?"), .read.messages, .read.channels)]
    Damaged { path: PathBuf, read: Ended },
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
