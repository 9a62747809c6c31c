//! The runtime's error type. Setup and teardown only: inside a loop a fault
//! becomes a counter, a flag and a safe state, never an `Err`.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum RuntimeError {
    #[error("iceoryx2: {0}")]
    Protocol(#[from] protocol::ProtocolError),
    #[error("iceoryx2 {what}: {reason}")]
    Ipc { what: &'static str, reason: String },
    #[error("plant model: {0}")]
    Plant(#[from] plant::PlantError),
    #[error("link model: {0}")]
    Link(#[from] link::LinkError),
    #[error("real-time setup: {0}")]
    Rt(#[from] rt::RtError),
    #[error("{0}")]
    Telemetry(#[from] telemetry::TelemetryError),
    #[error("{0}")]
    Results(#[from] results::ResultsError),
    #[error("{0}")]
    Recording(#[from] recording::RecordingError),
    #[error("writer thread: {0}")]
    WriterThread(String),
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
    #[error("rate {hz} Hz gives no whole-nanosecond period")]
    Rate { hz: f64 },
    #[error("timed out after {waited_s:.1} s waiting for {what}")]
    Timeout { what: String, waited_s: f64 },
    #[error(
        "{service} already has {others} other publisher(s): another device serves this namespace \
         (one device per namespace: stop it, or give this one its own --namespace)"
    )]
    DeviceTaken { service: String, others: usize },
    #[error("stopped by a signal before the run started")]
    Interrupted,
    #[error("{0}")]
    Other(String),
}

impl RuntimeError {
    pub(crate) fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        RuntimeError::Io {
            path: path.into(),
            source,
        }
    }
}
