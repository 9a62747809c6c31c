//! The two sides of the loop as pure step functions, shared verbatim by the
//! lockstep simulator and the real-time master/slave processes, for every
//! scenario of the library ([`scenario`]): the paper's vehicle
//! ([`vehicle`]), the delayed PD two-mass benchmark ([`two_mass`]) and wall
//! contact ([`wall`]), each with its sides, rows and metrics; what crosses
//! the link between sides is in [`ports`], what every row offers in [`row`];
//! what the vehicle's sides read from and write to their devices in
//! [`hardware`].
//!
//! No clock reads, no IO, no allocation in `step`: time comes in as an
//! argument, so the simulator and a replay are exact.

pub mod device;
pub mod hardware;
pub mod ports;
pub mod row;
pub mod scenario;
pub mod two_mass;
pub mod units;
pub mod vehicle;
pub mod wall;
pub mod watchdog;

pub use device::Device;
pub use hardware::{VehicleHardware, WheelHardware};
pub use ports::{CommandIn, CommandOut, FeedbackIn, FeedbackOut};
pub use row::{Accumulate, Probes, Row, feed};
pub use scenario::{Scenario, TwoMassPd, Vehicle, WallContact};
// What `with_scenario!` matches on, as `$crate::ScenarioKind`.
pub use config::ScenarioKind;
pub use units::UnitMap;
pub use vehicle::master::MasterSide;
pub use vehicle::metrics::{Metrics, MetricsAccumulator};
pub use vehicle::rows::{MasterRow, SlaveRow};
pub use vehicle::slave::SlaveSide;
