//! One telemetry row per loop step. The same schema is written by the
//! simulator and by the real-time processes, so runs can be compared column
//! by column. Column names are a user-facing interface: keep them.

use serde::{Deserialize, Serialize};

use crate::row::{Probes, Row};

/// Master side, one row per 1 kHz step.
///
/// `f_mc` is the received feedback before the controller and `f_fb` what the
/// wheel gets, both in the units the master observer sees (see
/// `observer_units.master_force`); `po_m` and `f_pc` are exactly the observer
/// and controller values of that step.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct MasterRow {
    pub t_s: f64,
    pub x_hd_rad: f64,
    pub x_m_rad: f64,
    pub v_m_rad_s: f64,
    pub f_h_nm: f64,
    pub f_mc: f64,
    pub po_m: f64,
    pub f_pc: f64,
    pub f_fb: f64,
    /// Torque the motor applied to the wheel after the torque limit (Nm).
    pub motor_torque_nm: f64,
    /// 1 when the passivity controller acted on this step.
    pub pc_active: u8,
    /// Bit 0 (1): the feedback watchdog holds the feedback ramped towards
    /// zero; bit 1 (2): the wheel gives no valid state, no torque.
    pub watchdog: u8,
    /// Age of the newest feedback sample at this step (s); -1 before the first.
    pub feedback_age_s: f64,
}

/// Slave side, one row per 5 Hz step.
///
/// `f_s` is exactly the force the slave observer used on that step, in its
/// units (`ptdpc.slave.force_unit`); `v_sc_rad_s` is the velocity it used,
/// always written in rad/s (under the deg/s reading the observer saw exactly
/// `v_sc_rad_s · 180/π`); `po_s` and `v_pc` are in the observer's units; `x_sc_rad` is the commanded
/// steering angle and `x_sc_without_pc_rad` the same without the passivity
/// controller's accumulated contribution.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct SlaveRow {
    pub t_s: f64,
    pub x_d_rad: f64,
    pub v_sc_rad_s: f64,
    pub f_s: f64,
    pub po_s: f64,
    pub v_pc: f64,
    /// Steering velocity command after the controller (rad/s, vehicle).
    pub v_cmd_rad_s: f64,
    pub x_sc_rad: f64,
    pub x_sc_without_pc_rad: f64,
    pub x_a_rad: f64,
    pub wheel_force_lbf: f64,
    pub vehicle_speed_m_s: f64,
    pub pc_active: u8,
    /// Bit 0 (1): the command watchdog holds the steering and stops the
    /// vehicle; bit 1 (2): the vehicle gives no valid state, the same.
    pub watchdog: u8,
    /// Age of the newest command sample at this step (s); -1 before the first.
    pub command_age_s: f64,
}

impl Probes for MasterRow {
    const PROBES: [&'static str; 4] = ["po_m", "f_pc", "f_fb", "x_m_rad"];
    #[inline]
    fn probe_values(&self) -> [f64; 4] {
        [self.po_m, self.f_pc, self.f_fb, self.x_m_rad]
    }
}

impl Probes for SlaveRow {
    const PROBES: [&'static str; 4] = ["po_s", "v_pc", "x_sc_rad", "x_a_rad"];
    #[inline]
    fn probe_values(&self) -> [f64; 4] {
        [self.po_s, self.v_pc, self.x_sc_rad, self.x_a_rad]
    }
}

impl Row for MasterRow {
    fn t_s(&self) -> f64 {
        self.t_s
    }
    fn watchdog(&self) -> u8 {
        self.watchdog
    }
}

impl Row for SlaveRow {
    fn t_s(&self) -> f64 {
        self.t_s
    }
    fn watchdog(&self) -> u8 {
        self.watchdog
    }
}
