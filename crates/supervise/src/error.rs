//! Errors of supervising a run (never of the processes' loops).

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum SuperviseError {
    #[error("iceoryx2: {0}")]
    Protocol(#[from] protocol::ProtocolError),
    #[error("{0}")]
    Telemetry(#[from] telemetry::TelemetryError),
    #[error("{0}")]
    Results(#[from] results::ResultsError),
    #[error("{0}")]
    Recording(#[from] recording::RecordingError),
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("rate {hz} Hz gives no whole-nanosecond period")]
    Rate { hz: f64 },
    #[error("timed out after {waited_s:.1} s waiting for {what}")]
    Timeout { what: String, waited_s: f64 },
    #[error("stopped by a signal before the run started")]
    Interrupted,
    #[error("could not start {role}: {source}")]
    Spawn {
        role: &'static str,
        source: std::io::Error,
    },
    #[error("{role} exited before it was ready ({exit})")]
    EarlyExit { role: &'static str, exit: String },
    #[error("invalid duration {text:?}: {reason}")]
    Duration { text: String, reason: &'static str },
    #[error("config: {0}")]
    Config(String),
    #[error("no process recorded anything for {out}")]
    NothingRecorded { out: PathBuf },
}

impl SuperviseError {
    pub(crate) fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        SuperviseError::Io {
            path: path.into(),
            source,
        }
    }
}

/// The period of `hz` in ns, as the loops round it.
pub(crate) fn period_ns(hz: f64) -> Result<u64, SuperviseError> {
    config::period_ns(hz).ok_or(SuperviseError::Rate { hz })
}
