//! Errors of set-up only: recording inside a loop never fails.

#[derive(Debug, thiserror::Error)]
pub enum TelemetryError {
    #[error("{0}")]
    Rt(#[from] rt::RtError),
    #[error("histogram {0}")]
    Histogram(String),
}
