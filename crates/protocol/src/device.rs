//! The device protocol: how a side reaches hardware that runs in a process
//! of its own (a driver in any language iceoryx2 speaks, or `telepass
//! plant`). Per device three services in the run's namespace:
//!
//! - `device/{wheel|vehicle}/state`: device → side, the newest sensor
//!   reading, stamped with the device's own clock and counted by its own
//!   `seq`;
//! - `device/{wheel|vehicle}/command`: side → device, one command per side
//!   step, echoing the state it was computed from (so the device measures
//!   sensing → actuation on its own clock) and carrying the lifecycle the
//!   side asks for;
//! - `device/{wheel|vehicle}/status`: device → anyone, its heartbeat with
//!   its lifecycle (unconfigured → inactive → active, as ros2_control's
//!   hardware components).
//!
//! A side never waits for a device inside its loop: it takes the newest
//! valid state and writes one command. Validation is the runtime's usual
//! (`crate::validate`): non-finite, out of range, a `seq` that does not
//! advance, a device clock that goes backwards are rejected and counted.

use iceoryx2::prelude::ZeroCopySend;

use crate::layout::wire_struct;
use crate::samples::wire_enum;
use crate::validate::{Reject, Validator, within};

wire_struct! {
    /// Wheel → master on `device/wheel/state`, every device period.
    type_name = "telepass::WheelStateSample::v1";
    pub struct WheelStateSample {
        /// The device's own count, +1 per sample from 1; never repeats while the device runs.
        seq: u64 ["count"],
        /// The device's own clock when the sensors were read (any monotonic clock).
        stamp_ns: u64 ["ns"],
        /// Wheel angle (positive: steering left).
        x_rad: f64 ["rad"],
        /// Wheel angular velocity.
        v_rad_s: f64 ["rad/s"],
        /// The human's torque on the rim where a sensor measures it (see flags bit 0; else 0).
        human_torque_nm: f64 ["Nm"],
        /// Torque the motor applies now, after its limit and the device's watchdog.
        motor_torque_nm: f64 ["Nm"],
        /// Bit 0: `human_torque_nm` is measured; bit 1: the device's command watchdog holds the motor at zero.
        flags: u64 ["bits"],
    }
}

wire_struct! {
    /// Master → wheel on `device/wheel/command`, every master step.
    type_name = "telepass::WheelCommandSample::v1";
    pub struct WheelCommandSample {
        /// The master's step on the run timeline + 1 (as its `CommandSample`).
        seq: u64 ["count"],
        /// CLOCK_MONOTONIC of the master when it published.
        t_send_ns: u64 ["ns"],
        /// `seq` of the newest state this command was computed from (0: none).
        state_seq: u64 ["count"],
        /// That state's `stamp_ns`, echoed unchanged (the device's clock).
        state_stamp_ns: u64 ["ns"],
        /// Motor torque to apply until the next command (positive resists positive motion).
        motor_torque_nm: f64 ["Nm"],
        /// Lifecycle the master asks for: 1 inactive, 2 active (0: no request).
        request: u32 ["enum"],
        /// Bit 0: the master is in its safe state (the torque is zero for that reason).
        flags: u32 ["bits"],
    }
}

wire_struct! {
    /// Vehicle → slave on `device/vehicle/state`, every device period.
    type_name = "telepass::VehicleStateSample::v1";
    pub struct VehicleStateSample {
        /// The device's own count, +1 per sample from 1; never repeats while the device runs.
        seq: u64 ["count"],
        /// The device's own clock when the sensors were read.
        stamp_ns: u64 ["ns"],
        /// Steering angle at the wheels.
        x_a_rad: f64 ["rad"],
        /// Steering rate at the wheels.
        v_a_rad_s: f64 ["rad/s"],
        /// Tie-rod load cell (positive resists positive steering).
        load_cell_lbf: f64 ["lbf"],
        /// Forward speed.
        speed_m_s: f64 ["m/s"],
        /// Bit 1: the device's command watchdog holds the steering and stops the vehicle.
        flags: u64 ["bits"],
    }
}

wire_struct! {
    /// Slave → vehicle on `device/vehicle/command`, every slave step.
    type_name = "telepass::VehicleCommandSample::v1";
    pub struct VehicleCommandSample {
        /// The slave's step on the run timeline + 1 (as its `FeedbackSample`).
        seq: u64 ["count"],
        /// CLOCK_MONOTONIC of the slave when it published.
        t_send_ns: u64 ["ns"],
        /// `seq` of the newest state this command was computed from (0: none).
        state_seq: u64 ["count"],
        /// That state's `stamp_ns`, echoed unchanged (the device's clock).
        state_stamp_ns: u64 ["ns"],
        /// Steering setpoint at the wheels, held until the next command.
        steering_rad: f64 ["rad"],
        /// Forward speed setpoint (0: stop).
        speed_m_s: f64 ["m/s"],
        /// Lifecycle the slave asks for: 1 inactive, 2 active (0: no request).
        request: u32 ["enum"],
        /// Bit 0: the slave is in its safe state (hold the steering, stop).
        flags: u32 ["bits"],
    }
}

wire_struct! {
    /// Device → anyone on `device/{wheel|vehicle}/status`, at the device's heartbeat rate.
    type_name = "telepass::DeviceStatusSample::v1";
    pub struct DeviceStatusSample {
        /// The device's own clock when written.
        t_ns: u64 ["ns"],
        /// `seq` of the newest state published.
        state_seq: u64 ["count"],
        /// Commands accepted so far.
        commands: u64 ["count"],
        /// Commands rejected by the device's validation so far.
        rejected: u64 ["count"],
        /// Times the device's command watchdog put it in its safe state.
        watchdog_trips: u64 ["count"],
        /// OS process id of the driver.
        pid: u32 ["-"],
        /// 1 wheel, 2 vehicle.
        device: u32 ["enum"],
        /// 0 unconfigured, 1 inactive, 2 active, 3 finalized.
        lifecycle: u32 ["enum"],
        /// Bit 0: the device's command watchdog holds it safe now.
        flags: u32 ["bits"],
    }
}

/// `WheelStateSample::flags`, `VehicleStateSample::flags` bits.
pub mod state_flags {
    /// The wheel reports a measured human torque.
    pub const HUMAN_TORQUE: u64 = 1 << 0;
    /// The device's own command watchdog holds it in its safe state.
    pub const DEVICE_SAFE: u64 = 1 << 1;
}

/// `WheelCommandSample::flags`, `VehicleCommandSample::flags` bits.
pub mod command_flags {
    /// The side is in its safe state.
    pub const SAFE_STATE: u32 = 1 << 0;
}

wire_enum! {
    /// `DeviceStatusSample::device`: which hardware.
    DeviceKind { Wheel = 1 => "wheel", Vehicle = 2 => "vehicle" }
}

wire_enum! {
    /// A device's lifecycle (`DeviceStatusSample::lifecycle`) and what a
    /// side asks for (`request`): a device configures itself (unconfigured
    /// → inactive), follows the side's requests between inactive and
    /// active, and moves nothing unless active.
    Lifecycle {
        Unconfigured = 0 => "unconfigured",
        Inactive = 1 => "inactive",
        Active = 2 => "active",
        Finalized = 3 => "finalized",
    }
}

impl DeviceKind {
    /// `device/{kind}/state`.
    pub const fn state_service(self) -> &'static str {
        match self {
            DeviceKind::Wheel => "device/wheel/state",
            DeviceKind::Vehicle => "device/vehicle/state",
        }
    }

    /// `device/{kind}/command`.
    pub const fn command_service(self) -> &'static str {
        match self {
            DeviceKind::Wheel => "device/wheel/command",
            DeviceKind::Vehicle => "device/vehicle/command",
        }
    }

    /// `device/{kind}/status`.
    pub const fn status_service(self) -> &'static str {
        match self {
            DeviceKind::Wheel => "device/wheel/status",
            DeviceKind::Vehicle => "device/vehicle/status",
        }
    }

    /// Its three services as `LAYOUT.md` and `ns-info` list them: (name,
    /// publisher → subscriber, payload), state, command, status.
    pub const fn services(self) -> [(&'static str, &'static str, &'static str); 3] {
        match self {
            DeviceKind::Wheel => [
                (
                    self.state_service(),
                    "wheel device → master",
                    "WheelStateSample",
                ),
                (
                    self.command_service(),
                    "master → wheel device",
                    "WheelCommandSample",
                ),
                (
                    self.status_service(),
                    "wheel device → anyone",
                    "DeviceStatusSample",
                ),
            ],
            DeviceKind::Vehicle => [
                (
                    self.state_service(),
                    "vehicle device → slave",
                    "VehicleStateSample",
                ),
                (
                    self.command_service(),
                    "slave → vehicle device",
                    "VehicleCommandSample",
                ),
                (
                    self.status_service(),
                    "vehicle device → anyone",
                    "DeviceStatusSample",
                ),
            ],
        }
    }

    /// The side that drives this device.
    pub const fn side(self) -> crate::samples::Role {
        match self {
            DeviceKind::Wheel => crate::samples::Role::Master,
            DeviceKind::Vehicle => crate::samples::Role::Slave,
        }
    }

    /// The role of `telepass plant --role {kind}`, the simulated device.
    pub const fn plant_role(self) -> crate::samples::Role {
        match self {
            DeviceKind::Wheel => crate::samples::Role::Wheel,
            DeviceKind::Vehicle => crate::samples::Role::Vehicle,
        }
    }
}

/// Envelopes a device's readings and a side's commands must respect:
/// loose physical bounds that reject garbage, not unusual values.
/// - angles `π`: half a wheel turn; the steering lock is 0.3 rad;
/// - rates 50 rad/s: far above a human flicking a 5 Nm wheel;
/// - torques 100 Nm: twenty times the wheel's 5.2 Nm motor;
/// - load cell 300 lbf: the TS-250 saturates at 250;
/// - speed 20 m/s: a hundred times the RobuCAR's cruise.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DeviceLimits {
    pub max_abs_angle_rad: f64,
    pub max_abs_rate_rad_s: f64,
    pub max_abs_torque_nm: f64,
    pub max_abs_force_lbf: f64,
    pub max_abs_speed_m_s: f64,
}

impl Default for DeviceLimits {
    fn default() -> Self {
        Self {
            max_abs_angle_rad: core::f64::consts::PI,
            max_abs_rate_rad_s: 50.0,
            max_abs_torque_nm: 100.0,
            max_abs_force_lbf: 300.0,
            max_abs_speed_m_s: 20.0,
        }
    }
}

/// The validator of one device stream: the runtime's sequence rule (a
/// `seq` that does not advance is a duplicate or backwards) plus the
/// device's clock, which must advance too.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct DeviceValidator {
    seq: Validator,
    last_stamp_ns: Option<u64>,
}

impl DeviceValidator {
    pub const fn new() -> Self {
        Self {
            seq: Validator::new(),
            last_stamp_ns: None,
        }
    }

    /// Forgets the stream's position: a restarted device counts from 1
    /// again on a new clock. Called on a new driver pid in its status,
    /// never on a data sample's say-so.
    pub fn reset(&mut self) {
        self.seq.reset_sequence();
        self.last_stamp_ns = None;
    }

    /// The accepted count and the rejections per reason.
    pub fn validator(&self) -> &Validator {
        &self.seq
    }

    fn stamped(&self, seq: u64, stamp_ns: u64) -> Result<(), Reject> {
        self.seq.sequence(seq)?;
        match self.last_stamp_ns {
            Some(last) if stamp_ns <= last => Err(Reject::StampBackwards {
                got: stamp_ns,
                last,
            }),
            _ => Ok(()),
        }
    }

    fn conclude(&mut self, seq: u64, stamp_ns: u64, r: Result<(), Reject>) -> Result<(), Reject> {
        let r = self.seq.conclude(seq, r);
        if r.is_ok() {
            self.last_stamp_ns = Some(stamp_ns);
        }
        r
    }

    pub fn check_wheel_state(
        &mut self,
        s: &WheelStateSample,
        l: &DeviceLimits,
    ) -> Result<(), Reject> {
        let r = self.stamped(s.seq, s.stamp_ns).and_then(|()| {
            within(s.x_rad, l.max_abs_angle_rad, "x_rad")?;
            within(s.v_rad_s, l.max_abs_rate_rad_s, "v_rad_s")?;
            within(s.human_torque_nm, l.max_abs_torque_nm, "human_torque_nm")?;
            within(s.motor_torque_nm, l.max_abs_torque_nm, "motor_torque_nm")
        });
        self.conclude(s.seq, s.stamp_ns, r)
    }

    pub fn check_vehicle_state(
        &mut self,
        s: &VehicleStateSample,
        l: &DeviceLimits,
    ) -> Result<(), Reject> {
        let r = self.stamped(s.seq, s.stamp_ns).and_then(|()| {
            within(s.x_a_rad, l.max_abs_angle_rad, "x_a_rad")?;
            within(s.v_a_rad_s, l.max_abs_rate_rad_s, "v_a_rad_s")?;
            within(s.load_cell_lbf, l.max_abs_force_lbf, "load_cell_lbf")?;
            within(s.speed_m_s, l.max_abs_speed_m_s, "speed_m_s")
        });
        self.conclude(s.seq, s.stamp_ns, r)
    }

    /// A command's `t_send_ns` is the side's clock, which advances like a
    /// device's: the same two rules hold.
    pub fn check_wheel_command(
        &mut self,
        c: &WheelCommandSample,
        l: &DeviceLimits,
    ) -> Result<(), Reject> {
        let r = self.stamped(c.seq, c.t_send_ns).and_then(|()| {
            within(c.motor_torque_nm, l.max_abs_torque_nm, "motor_torque_nm")?;
            request(c.request)
        });
        self.conclude(c.seq, c.t_send_ns, r)
    }

    pub fn check_vehicle_command(
        &mut self,
        c: &VehicleCommandSample,
        l: &DeviceLimits,
    ) -> Result<(), Reject> {
        let r = self.stamped(c.seq, c.t_send_ns).and_then(|()| {
            within(c.steering_rad, l.max_abs_angle_rad, "steering_rad")?;
            within(c.speed_m_s, l.max_abs_speed_m_s, "speed_m_s")?;
            request(c.request)
        });
        self.conclude(c.seq, c.t_send_ns, r)
    }
}

/// 0 (no request), inactive or active: a side never asks for more.
fn request(v: u32) -> Result<(), Reject> {
    let asked = Lifecycle::from_wire(v);
    if v == 0 || matches!(asked, Some(Lifecycle::Inactive | Lifecycle::Active)) {
        Ok(())
    } else {
        Err(Reject::OutOfRange { field: "request" })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn wheel(seq: u64, stamp_ns: u64, x_rad: f64) -> WheelStateSample {
        WheelStateSample {
            seq,
            stamp_ns,
            x_rad,
            ..Default::default()
        }
    }

    #[test]
    fn a_wheel_stream_must_advance_in_seq_and_clock() {
        let l = DeviceLimits::default();
        let mut v = DeviceValidator::new();
        assert!(v.check_wheel_state(&wheel(1, 100, 0.1), &l).is_ok());
        assert_eq!(
            v.check_wheel_state(&wheel(1, 200, 0.1), &l),
            Err(Reject::Duplicate { seq: 1 })
        );
        assert_eq!(
            v.check_wheel_state(&wheel(2, 100, 0.1), &l),
            Err(Reject::StampBackwards {
                got: 100,
                last: 100
            })
        );
        assert!(v.check_wheel_state(&wheel(5, 101, 0.1), &l).is_ok());
        let c = v.validator().counts();
        assert_eq!(
            (c.duplicate, c.seq_backwards, v.validator().accepted()),
            (1, 1, 2)
        );
        // A restarted device counts from 1 on a new clock.
        v.reset();
        assert!(v.check_wheel_state(&wheel(1, 7, 0.0), &l).is_ok());
    }

    #[test]
    fn non_finite_and_out_of_range_readings_are_rejected_and_named() {
        let l = DeviceLimits::default();
        let mut v = DeviceValidator::new();
        assert_eq!(
            v.check_wheel_state(&wheel(1, 1, f64::NAN), &l),
            Err(Reject::NonFinite { field: "x_rad" })
        );
        let fast = WheelStateSample {
            v_rad_s: 51.0,
            ..wheel(2, 2, 0.0)
        };
        assert_eq!(
            v.check_wheel_state(&fast, &l),
            Err(Reject::OutOfRange { field: "v_rad_s" })
        );
        let car = VehicleStateSample {
            seq: 3,
            stamp_ns: 3,
            load_cell_lbf: f64::INFINITY,
            ..Default::default()
        };
        assert_eq!(
            v.check_vehicle_state(&car, &l),
            Err(Reject::NonFinite {
                field: "load_cell_lbf"
            })
        );
        // A rejected sample moves neither the sequence nor the clock.
        assert!(v.check_wheel_state(&wheel(1, 1, 0.0), &l).is_ok());
    }

    #[test]
    fn commands_ask_only_for_inactive_or_active() {
        let l = DeviceLimits::default();
        let mut v = DeviceValidator::new();
        let mut c = WheelCommandSample {
            seq: 1,
            t_send_ns: 10,
            request: Lifecycle::Active.to_wire(),
            ..Default::default()
        };
        assert!(v.check_wheel_command(&c, &l).is_ok());
        c.seq = 2;
        c.t_send_ns = 11;
        c.request = Lifecycle::Finalized.to_wire();
        assert_eq!(
            v.check_wheel_command(&c, &l),
            Err(Reject::OutOfRange { field: "request" })
        );
        let car = VehicleCommandSample {
            seq: 3,
            t_send_ns: 12,
            steering_rad: 4.0,
            ..Default::default()
        };
        assert_eq!(
            v.check_vehicle_command(&car, &l),
            Err(Reject::OutOfRange {
                field: "steering_rad"
            })
        );
    }

    #[test]
    fn services_are_under_device_and_name_their_kind() {
        for k in DeviceKind::ALL {
            for s in [k.state_service(), k.command_service(), k.status_service()] {
                assert!(s.starts_with(&format!("device/{}/", k.name())), "{s}");
            }
            assert_eq!(DeviceKind::from_name(k.name()), Some(k));
            assert_eq!(k.plant_role().name(), k.name());
        }
    }
}
