//! Recording for the real-time loops, and the files it produces.
//!
//! - In the loop (allocation-free, lock-free): [`live::Hist`] whole-run
//!   histograms, [`loop_timing::LoopRecorder`], [`hops::RxStats`] /
//!   [`hops::HopTx`], [`seqmap::SeqMap`], the [`live`] counters and interval
//!   histograms, and the producing end of the telemetry [`ring`].
//! - Beside it: the [`writer`] thread, which streams rows to CSV and live
//!   statistics to `.hlog` and `<role>-snapshot.json` ([`snapshot`]) while
//!   the run goes.
//! - After it: the result types ([`result::ProcessResult`],
//!   [`seqfile::SeqFile`]) and their files ([`files`]), read back by the
//!   supervisor and the soak.

pub mod csv;
mod error;
pub mod files;
pub mod hist;
pub mod hops;
pub mod live;
pub mod loop_timing;
pub mod recording;
pub mod result;
pub mod ring;
pub mod seqfile;
pub mod seqmap;
pub mod snapshot;
pub mod tap;
pub mod writer;

pub use error::RecordError;
pub use files::{read_json, result_path, snapshot_path, write_json_atomic};
pub use hist::HistDump;
pub use live::Hist;
pub use result::{ProcessResult, RtRecord, StopReason};
