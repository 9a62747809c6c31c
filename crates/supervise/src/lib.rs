//! Supervision and verdicts, off every real-time path:
//! - [`supervisor`]: `telepass run` starts the shim, slave and master as
//!   processes, waits for their readiness heartbeats, issues the common
//!   start, restarts a crashed one, forwards SIGINT/SIGTERM;
//! - [`collect`]: reads what the processes wrote (results, streamed rows),
//!   merges restarted incarnations, computes the paper's metrics;
//! - [`safe_state`]: the safe-state stretches in the rows, per fault;
//! - [`soak`] and [`accounting`]: `telepass soak` and its per-sequence
//!   verdict at every hop;
//! - [`bridged`]: the same accounting for processes started by hand, on one
//!   host or two joined by `telepass bridge` (`telepass account`);
//! - [`recordings`]: the processes' MCAP recordings merged into the run's;
//! - [`duration`]: `--duration` values.

pub mod accounting;
pub mod bridged;
pub mod collect;
pub mod duration;
mod error;
pub mod recordings;
pub mod safe_state;
pub mod soak;
pub mod supervisor;

pub use collect::{Fault, ModeRun};
pub use duration::parse_duration_s;
pub use error::SuperviseError;
pub use supervisor::{SupervisorOpts, describe_exit};
