//! The hardware seam: what a side reads from and writes to its device, apart
//! from what telepass owns (passivity observer and controller, scaling and
//! coupling, watchdog and safe state, rows). `MasterSide<W: WheelHardware>`
//! and `SlaveSide<V: VehicleHardware>` default to the simulated devices
//! ([`SimWheel`], [`SimVehicle`]), so the simulator's numbers are those of
//! the models themselves.
//!
//! Contract, both traits (checked by [`conformance`], for any implementation):
//! - one `read` then one `write` per side step, never blocking, never
//!   allocating; reads are finite;
//! - a read is `None` when the hardware has no valid reading newer than the
//!   side's device timeout (a device process that stopped, or sends only
//!   garbage): the side then holds its safe state (no torque on the wheel;
//!   hold the steering and stop the vehicle) and says so in its row's
//!   `watchdog` column (bit 1, [`DEVICE_STALE`]);
//! - the side validates commands before writing them (finite, steering
//!   within the mechanical limit), yet an implementation must survive a bad
//!   one: a non-finite torque counts as none, a non-finite steering setpoint
//!   holds the angle, a non-finite speed setpoint stops the vehicle; nothing
//!   non-finite ever comes back in a read.

pub mod conformance;
mod late;
pub mod mass;
mod sim;

pub use late::{OneCycleLate, one_cycle_late_sim_wheel};
pub use mass::{MassHardware, MassReading, SimMass};
/// The command rule of every implementation: non-finite is none, then the limit.
pub use plant::limited;
pub use sim::{SimVehicle, SimWheel};

/// The rows' `watchdog` column is bits: bit 0 the link watchdog (the
/// peer's samples are stale), bit 1 the hardware (no valid reading).
pub const LINK_STALE: u8 = 1 << 0;
pub const DEVICE_STALE: u8 = 1 << 1;

/// What the wheel's sensors give at the start of a master period.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct WheelReading {
    pub x_rad: f64,
    pub v_rad_s: f64,
    /// The human's torque on the rim (Nm) where a sensor measures it.
    pub human_torque_nm: Option<f64>,
}

/// The haptic wheel (master).
pub trait WheelHardware {
    /// Sensors for the period of length `dt_s` ending at `t_s`. Takes
    /// `&mut self` and the time because a simulated wheel moves its
    /// simulated hand here; a driver ignores both times.
    fn read(&mut self, t_s: f64, dt_s: f64) -> Option<WheelReading>;
    /// Motor torque for that period (Nm; positive resists positive
    /// motion, the paper's feedback sign). Returns the torque the motor
    /// applies, after its own limit.
    fn write(&mut self, motor_torque_nm: f64, dt_s: f64) -> f64;
}

/// What the vehicle's sensors give at a slave step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct VehicleReading {
    /// Steering angle and rate at the wheels.
    pub x_a_rad: f64,
    pub v_a_rad_s: f64,
    /// The tie-rod load cell (lbf; positive resists positive steering).
    pub load_cell_lbf: f64,
    pub speed_m_s: f64,
}

/// The drive-by-wire vehicle (slave).
pub trait VehicleHardware {
    /// Sensors at `t_s`; a simulated vehicle first moves under the
    /// setpoints held since the previous read.
    fn read(&mut self, t_s: f64) -> Option<VehicleReading>;
    /// Setpoints held until the next write.
    fn write(&mut self, steering_rad: f64, speed_m_s: f64);
}
