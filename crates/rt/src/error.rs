//! The crate's error type. Nothing on a real-time path returns it: the timer and the recorders
//! count faults instead, so only set-up and IO (histogram creation, `.hlog` writing) can fail.

use std::path::PathBuf;

/// Errors from set-up and IO in the `rt` crate.
#[derive(Debug, thiserror::Error)]
pub enum RtError {
    /// The histogram bounds were rejected by hdrhistogram.
    #[error("histogram `{name}` with max {max_ns} ns: {reason}")]
    HistogramBounds {
        name: String,
        max_ns: u64,
        reason: String,
    },
    /// A file could not be created or written.
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// An interval histogram could not be serialised into the `.hlog`.
    #[error("{path}: writing interval log: {reason}")]
    Hlog { path: PathBuf, reason: String },
    /// Interval-log tags may not contain ',', ' ', '\r' or '\n'.
    #[error("invalid interval-log tag {0:?}: it may not contain ',', ' ', CR or LF")]
    InvalidTag(String),
    /// An interval start offset or duration that is negative, NaN or too large.
    #[error("invalid interval time {what} = {value_s} s")]
    InvalidIntervalTime { what: &'static str, value_s: f64 },
    /// `clock_nanosleep` failed with something other than EINTR.
    #[error("clock_nanosleep: errno {errno}")]
    Clock { errno: i32 },
}
