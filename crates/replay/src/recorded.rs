//! A side whose hardware was a device process (`[hardware] ... =
//! "device"`, `--hil`), re-run from what its rows hold of the device: each
//! row has the reading the side's step used (the master's `x_m_rad`,
//! `v_m_rad_s`, `f_h_nm`; the slave's `x_a_rad`, `wheel_force_lbf`,
//! `vehicle_speed_m_s`) and whether there was one (`watchdog` bit 1). The
//! side's own code runs again on those readings and on the samples its
//! lane received, and every column it computes (the observer, the
//! controller, the coupling, the torque sent, the watchdogs, the metrics'
//! inputs) is compared bit for bit. What is not re-run is the device
//! itself: its process is not part of the side's recording.

use std::cell::Cell;
use std::rc::Rc;

use serde_json::Value;
use teleop::hardware::{
    DEVICE_STALE, VehicleHardware, VehicleReading, WheelHardware, WheelReading,
};

use crate::ReplayError;

/// The hardware of a replayed device side: the reading of the row being
/// re-run, set before each step.
pub struct Recorded<R> {
    next: Rc<Cell<Option<R>>>,
    /// The wheel link's clamp (`runtime::device::DeviceLink::with_motor_limit`).
    motor_limit_nm: f64,
}

impl<R> std::fmt::Debug for Recorded<R> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Recorded")
            .field("motor_limit_nm", &self.motor_limit_nm)
            .finish_non_exhaustive()
    }
}

/// Sets the reading a [`Recorded`] gives at the next step.
pub struct Feed<R>(Rc<Cell<Option<R>>>);

impl<R> std::fmt::Debug for Feed<R> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Feed")
    }
}

impl<R: Copy> Feed<R> {
    pub fn set(&self, r: Option<R>) {
        self.0.set(r);
    }
}

/// A recorded hardware and its feed.
pub fn recorded<R>(motor_limit_nm: f64) -> (Recorded<R>, Feed<R>) {
    let next = Rc::new(Cell::new(None));
    (
        Recorded {
            next: next.clone(),
            motor_limit_nm: motor_limit_nm.abs(),
        },
        Feed(next),
    )
}

impl WheelHardware for Recorded<WheelReading> {
    fn read(&mut self, _t_s: f64, _dt_s: f64) -> Option<WheelReading> {
        self.next.take()
    }

    /// As the device link writes: a finite torque clamped to the motor's
    /// peak, what the row records as applied.
    fn write(&mut self, motor_torque_nm: f64, _dt_s: f64) -> f64 {
        plant::limited(motor_torque_nm, self.motor_limit_nm)
    }
}

impl VehicleHardware for Recorded<VehicleReading> {
    fn read(&mut self, _t_s: f64) -> Option<VehicleReading> {
        self.next.take()
    }

    fn write(&mut self, _steering_rad: f64, _speed_m_s: f64) {}
}

fn field(row: &Value, name: &str, label: &str) -> Result<f64, ReplayError> {
    row.get(name).and_then(Value::as_f64).ok_or_else(|| {
        ReplayError::Device(format!(
            "{label}: a row has no number in {name}, the device reading it must hold"
        ))
    })
}

/// Whether the row's step had a reading (`watchdog` bit 1 clear).
fn had_reading(row: &Value) -> bool {
    row.get("watchdog")
        .and_then(Value::as_u64)
        .is_some_and(|w| w & u64::from(DEVICE_STALE) == 0)
}

/// The wheel reading a master row's step used.
pub fn wheel_reading(row: &Value, label: &str) -> Result<Option<WheelReading>, ReplayError> {
    if !had_reading(row) {
        return Ok(None);
    }
    Ok(Some(WheelReading {
        x_rad: field(row, "x_m_rad", label)?,
        v_rad_s: field(row, "v_m_rad_s", label)?,
        // 0 in the row without a rim sensor, which the step reads alike.
        human_torque_nm: Some(field(row, "f_h_nm", label)?),
    }))
}

/// The vehicle reading a slave row's step used (its steering rate goes
/// only into the feedback sample, not the row: 0 here).
pub fn vehicle_reading(row: &Value, label: &str) -> Result<Option<VehicleReading>, ReplayError> {
    if !had_reading(row) {
        return Ok(None);
    }
    Ok(Some(VehicleReading {
        x_a_rad: field(row, "x_a_rad", label)?,
        v_a_rad_s: 0.0,
        load_cell_lbf: field(row, "wheel_force_lbf", label)?,
        speed_m_s: field(row, "vehicle_speed_m_s", label)?,
    }))
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn a_row_gives_its_reading_or_none() {
        let row = json!({"x_m_rad": 0.1, "v_m_rad_s": -0.2, "f_h_nm": 0.0, "watchdog": 1});
        let r = wheel_reading(&row, "m").unwrap().unwrap();
        assert_eq!(
            (r.x_rad, r.v_rad_s, r.human_torque_nm),
            (0.1, -0.2, Some(0.0))
        );
        let stale = json!({"x_m_rad": 0.1, "v_m_rad_s": 0.0, "f_h_nm": 0.0, "watchdog": 3});
        assert!(wheel_reading(&stale, "m").unwrap().is_none());
        assert!(wheel_reading(&json!({"watchdog": 0}), "m").is_err());
        let (mut hw, feed) = recorded::<WheelReading>(5.2);
        feed.set(Some(r));
        assert_eq!(hw.read(0.0, 0.001), Some(r));
        assert_eq!(hw.read(0.0, 0.001), None, "one reading per step");
        assert_eq!(hw.write(9.0, 0.001), 5.2);
        assert_eq!(hw.write(f64::NAN, 0.001), 0.0);
    }
}
