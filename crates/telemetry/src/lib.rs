//! What the real-time loops record while they run: allocation-free,
//! lock-free and without IO (the writer thread beside the loops, in
//! `runtime::writer`, turns it into files).
//!
//! - [`live::Hist`] whole-run histograms and [`hist::HistDump`], their
//!   serialisable form;
//! - [`loop_timing::LoopRecorder`]: wake-up latency, period, execution time;
//! - [`hops::RxStats`] / [`hops::HopTx`]: per-hop receive and send statistics;
//! - [`seqmap::SeqMap`]: which sequence numbers arrived;
//! - the [`live`] counters and interval histograms, read by the writer;
//! - the lock-free telemetry [`ring`] and the sample [`tap`]s.

mod error;
pub mod hist;
pub mod hops;
pub mod live;
pub mod loop_timing;
pub mod ring;
pub mod seqmap;
pub mod tap;

pub use error::TelemetryError;
pub use hist::HistDump;
pub use live::Hist;
