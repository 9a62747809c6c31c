//! The files a run leaves behind and the types read back from them: each
//! process's result ([`result::ProcessResult`]), its sequence file
//! ([`seqfile::SeqFile`]), the live [`snapshot`], CSV rows ([`csv`]), and
//! the atomic JSON writes and paths behind them ([`files`]). File names and
//! JSON keys are interfaces: users' scripts read them.

pub mod csv;
mod error;
pub mod files;
pub mod result;
pub mod seqfile;
pub mod snapshot;

pub use error::ResultsError;
pub use files::{read_json, result_path, snapshot_path, write_json_atomic};
pub use result::{ProcessResult, RtRecord, StopReason};
