//! The real-time processes: the master (1 kHz), slave (5 Hz) and shim
//! (delay/loss link) as one loop ([`process_loop`]) over three kinds of
//! work ([`side::Side`] for the master and the slave, [`shim::Shim`]), on
//! iceoryx2 shared memory.
//!
//! Each loop runs the exact step code of the simulator (`teleop` devices,
//! `link` model) on an absolute CLOCK_MONOTONIC grid shared by all three
//! processes through the start command's `start_at_ns`. In the steady state
//! a loop does no IO and takes no lock; its memory (histograms, sequence
//! maps, delay lines, the telemetry ring) is allocated and touched before
//! the timer starts, and its rows and live statistics leave through a
//! lock-free ring and atomics to the process's [`writer`] thread, which
//! writes them to files (`results`) and the recording (`recording`).
//!
//! Layers, each depending only on those before it:
//! - [`port`] (traits), [`iox`] (iceoryx2), [`mem`] (in-memory);
//! - [`lanes`]: the one receive path and the one send path;
//! - [`control`]: heartbeats, start and stop ([`bridge_watch`]: when the
//!   bridges of a two-host deployment let it start);
//! - [`process_loop`]: the loop;
//! - [`codec`], [`side`], [`shim`]: what the roles do in it; [`device`]:
//!   a side's hardware as a device process; [`plant`]: the simulated
//!   hardware served as one;
//! - [`process`]: a whole process over iceoryx2.

pub mod bridge_watch;
pub mod codec;
pub mod control;
pub mod device;
mod error;
pub mod iox;
pub mod lanes;
pub mod mem;
mod opts;
pub mod plant;
pub mod port;
pub mod process;
pub mod process_loop;
pub mod shim;
pub mod side;
pub mod steady;
#[cfg(any(test, feature = "testing"))]
#[doc(hidden)]
pub mod testing;
pub mod writer;

pub use error::RuntimeError;
pub use iox::IoxNode;
pub use opts::ProcessOpts;
pub use process::{period_ns, run_plant, run_shim, run_side};
