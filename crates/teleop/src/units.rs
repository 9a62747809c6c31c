//! The unit reading of the passivity observers.
//!
//! The paper gives b = 80 (master) and b = 5 (slave) without units, so which
//! units the observers see is a config choice (`ptdpc.master.force_unit`,
//! `ptdpc.slave.force_unit`, `ptdpc.slave.velocity_unit`). Everything here
//! converts between the loop's native units (load cell lbf, rad, rad/s,
//! wheel torque Nm) and the observers' units, and maps each side's port
//! energy onto one common scale (master-side joules) so TDPA can compare
//! energy sent by one side with energy seen by the other.

use config::{Experiment, MasterForceUnit, SlaveForceUnit, SlaveVelocityUnit};

const NEWTON_PER_LBF: f64 = 4.448_221_615_260_5;

/// Conversion factors derived once from the config.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UnitMap {
    /// Master observer force = load-cell lbf × this.
    pub master_force_per_lbf: f64,
    /// Wheel torque (Nm) per master observer force unit.
    pub master_nm_per_obs: f64,
    /// Slave observer force = load-cell lbf × this.
    pub slave_force_per_lbf: f64,
    /// Slave observer velocity = steering rad/s × this.
    pub slave_velocity_per_rad_s: f64,
    /// Master-side joules per joule of master observer energy.
    pub master_obs_to_channel_j: f64,
    /// Master-side joules per joule of slave observer energy.
    pub slave_obs_to_channel_j: f64,
}

impl UnitMap {
    pub fn from_experiment(exp: &Experiment) -> Self {
        let gain = exp.feedback_gain_nm_per_lbf;
        let master_force_per_lbf = match exp.units.master_force {
            MasterForceUnit::LoadCellLbf => 1.0,
            MasterForceUnit::FeedbackNm => gain,
        };
        let slave_force_per_lbf = match exp.units.slave_force {
            SlaveForceUnit::Lbf => 1.0,
            SlaveForceUnit::Newton => NEWTON_PER_LBF,
        };
        let slave_velocity_per_rad_s = match exp.units.slave_velocity {
            SlaveVelocityUnit::RadPerS => 1.0,
            SlaveVelocityUnit::DegPerS => 180.0 / core::f64::consts::PI,
        };
        // Master power in observer units is f_obs·v_m = (lbf·scale)·v_m; in
        // wheel joules it is (lbf·gain)·v_m.
        let master_obs_to_channel_j = gain / master_force_per_lbf;
        // Slave power in observer units is (lbf·fs)·(v_sc·vs). The wheel sees
        // the same lbf times the gain, moving at v_sc / ratio.
        let slave_obs_to_channel_j =
            gain / (exp.steering_ratio * slave_force_per_lbf * slave_velocity_per_rad_s);
        Self {
            master_force_per_lbf,
            master_nm_per_obs: gain / master_force_per_lbf,
            slave_force_per_lbf,
            slave_velocity_per_rad_s,
            master_obs_to_channel_j,
            slave_obs_to_channel_j,
        }
    }
}
