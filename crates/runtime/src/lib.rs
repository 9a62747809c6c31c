//! The real-time runtime: the master (1 kHz), slave (5 Hz) and shim
//! (delay/loss link) process loops over iceoryx2 shared memory, and the
//! supervisor behind `telepass run`.
//!
//! Each loop runs the exact step code of the simulator (`teleop` sides,
//! `link` model) on an absolute CLOCK_MONOTONIC grid shared by all three
//! processes through the start command's `start_at_ns`. In the steady state
//! a loop does no IO and takes no lock; its memory (rows, histograms, delay
//! lines) is allocated and touched before the timer starts.

pub mod accounting;
mod collect;
mod common;
pub mod device;
pub mod duration;
mod error;
mod finish;
pub mod live;
pub mod master;
mod opts;
pub mod ports;
pub mod result;
pub mod seqfile;
pub mod seqmap;
pub mod shim;
mod side_io;
pub mod signals;
pub mod slave;
pub mod soak;
pub mod stats;
pub mod supervisor;

pub use collect::{Fault, ModeRun, safe_state_s};
pub use common::{ROW_CAP, period_ns};
pub use device::{MasterDevice, SlaveDevice};
pub use duration::parse_duration_s;
pub use error::RuntimeError;
pub use opts::{ProcessOpts, role_name};
pub use result::{ProcessResult, RtRecord, read_result, result_path};
pub use supervisor::{SupervisorOpts, describe_exit};
