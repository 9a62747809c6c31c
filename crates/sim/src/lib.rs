//! The lockstep simulator: the master and slave step code of `teleop`, the
//! `link` model in both directions, on a virtual nanosecond clock, for any
//! scenario of the library (`teleop::Scenario`).
//!
//! Deterministic: the same config and seed give bit-identical telemetry.
//! Faster than real time: nothing waits, nothing allocates in the loop.

pub mod boundary;
pub mod criteria;
pub mod engine;
pub mod perturb;
pub mod sweep;

pub use engine::{SimError, SimRun, simulate, simulate_as};
pub use sweep::ScenarioSweep;
