//! The two sides of the loop as pure step functions, shared verbatim by the
//! lockstep simulator and the real-time master/slave processes.
//!
//! No clock reads, no IO, no allocation in `step`: time comes in as an
//! argument, so the simulator and a replay are exact.

pub mod device;
pub mod master;
pub mod metrics;
pub mod slave;
pub mod telemetry;
pub mod units;
pub mod watchdog;

pub use device::Device;
pub use master::{CommandOut, FeedbackIn, MasterSide};
pub use metrics::{Metrics, MetricsAccumulator};
pub use slave::{CommandIn, FeedbackOut, SlaveSide};
pub use telemetry::{MasterRow, Probes, SlaveRow};
pub use units::UnitMap;
