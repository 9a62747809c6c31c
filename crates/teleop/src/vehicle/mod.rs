//! The paper's vehicle: the haptic wheel's side ([`master`]: master
//! passivity controller over a `WheelHardware`) and the RobuCAR's
//! ([`slave`]: slave passivity controller over a `VehicleHardware`),
//! their telemetry rows ([`rows`]) and the paper's metrics ([`metrics`]).
//! The other scenarios (`two_mass`, `wall`) have one module each in the
//! same shape.

pub mod master;
pub mod metrics;
pub mod rows;
pub mod slave;
