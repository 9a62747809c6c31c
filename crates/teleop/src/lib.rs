//! The two sides of the loop as pure step functions, shared verbatim by the
//! lockstep simulator and the real-time master/slave processes, for every
//! scenario of the library ([`scenario`]): the paper's vehicle
//! ([`master`], [`slave`]), the delayed PD two-mass benchmark
//! ([`two_mass`]) and wall contact ([`wall`]).
//!
//! No clock reads, no IO, no allocation in `step`: time comes in as an
//! argument, so the simulator and a replay are exact.

pub mod device;
pub mod master;
pub mod metrics;
pub mod row;
pub mod scenario;
pub mod slave;
pub mod telemetry;
pub mod two_mass;
pub mod units;
pub mod wall;
pub mod watchdog;

pub use device::Device;
pub use master::{CommandOut, FeedbackIn, MasterSide};
pub use metrics::{Metrics, MetricsAccumulator};
pub use row::{Accumulate, Row, feed};
pub use scenario::{Scenario, ScenarioFn, TwoMassPd, Vehicle, WallContact, dispatch};
pub use slave::{CommandIn, FeedbackOut, SlaveSide};
pub use telemetry::{MasterRow, Probes, SlaveRow};
pub use units::UnitMap;
