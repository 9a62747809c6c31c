//! Which units the passivity observers see.
//!
//! The paper gives b_m = 80 and b_s = 5 without units, and its signals cross
//! unit systems (the load cell reads lbf, the wheel motor takes Nm, the servo
//! reports angles). The observers' power F·v, and so the meaning of `b`,
//! depends on the units chosen, so the reading is a config choice.
//!
//! Convention for every `scale` here: **observer value = native value × scale**,
//! and a controller output in observer units is divided by the same scale to
//! get back to the native unit.

use serde::{Deserialize, Serialize};

const LBF_TO_N: f64 = 4.448_221_615_260_5;
const RAD_TO_DEG: f64 = 180.0 / core::f64::consts::PI;

/// Force unit of the master observer (its velocity is always the wheel's rad/s).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum MasterForceUnit {
    /// The slave's load-cell force in lbf, before the Nm-per-lbf feedback gain.
    #[serde(rename = "load_cell_lbf")]
    LoadCellLbf,
    /// The feedback torque in Nm, after the gain (the literal SI reading).
    #[serde(rename = "feedback_nm")]
    FeedbackNm,
}

impl MasterForceUnit {
    /// Observer force per Nm of feedback torque (native = the torque the
    /// wheel motor is commanded with): `1 / feedback_gain_nm_per_lbf` for
    /// `LoadCellLbf`, `1` for `FeedbackNm`. The config rejects a zero gain
    /// with `LoadCellLbf`, so this is finite for a loaded experiment.
    pub fn scale(self, feedback_gain_nm_per_lbf: f64) -> f64 {
        match self {
            MasterForceUnit::LoadCellLbf => 1.0 / feedback_gain_nm_per_lbf,
            MasterForceUnit::FeedbackNm => 1.0,
        }
    }

    /// Observer force per lbf of load-cell force (native = the force as
    /// received from the slave): `1` for `LoadCellLbf`,
    /// `feedback_gain_nm_per_lbf` for `FeedbackNm`.
    pub fn scale_from_lbf(self, feedback_gain_nm_per_lbf: f64) -> f64 {
        match self {
            MasterForceUnit::LoadCellLbf => 1.0,
            MasterForceUnit::FeedbackNm => feedback_gain_nm_per_lbf,
        }
    }
}

/// Force unit of the slave observer.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum SlaveForceUnit {
    #[serde(rename = "lbf")]
    Lbf,
    #[serde(rename = "newton")]
    Newton,
}

impl SlaveForceUnit {
    /// Observer force per lbf of load-cell reading (native = lbf):
    /// `1` for `Lbf`, `4.4482216152605` N/lbf for `Newton`.
    pub fn scale(self) -> f64 {
        match self {
            SlaveForceUnit::Lbf => 1.0,
            SlaveForceUnit::Newton => LBF_TO_N,
        }
    }
}

/// Velocity unit of the slave observer.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum SlaveVelocityUnit {
    #[serde(rename = "deg_s")]
    DegPerS,
    #[serde(rename = "rad_s")]
    RadPerS,
}

impl SlaveVelocityUnit {
    /// Observer velocity per rad/s of steering rate (native = rad/s):
    /// `180/π` for `DegPerS`, `1` for `RadPerS`.
    pub fn scale(self) -> f64 {
        match self {
            SlaveVelocityUnit::DegPerS => RAD_TO_DEG,
            SlaveVelocityUnit::RadPerS => 1.0,
        }
    }
}

/// The unit reading of both observers, from `[ptdpc.master]`/`[ptdpc.slave]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ObserverUnits {
    pub master_force: MasterForceUnit,
    pub slave_force: SlaveForceUnit,
    pub slave_velocity: SlaveVelocityUnit,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scales_follow_the_documented_convention() {
        let g = 1.0 / 270.0;
        assert!((MasterForceUnit::LoadCellLbf.scale(g) - 270.0).abs() < 1e-9);
        assert_eq!(MasterForceUnit::FeedbackNm.scale(g), 1.0);
        assert_eq!(MasterForceUnit::LoadCellLbf.scale_from_lbf(g), 1.0);
        assert_eq!(MasterForceUnit::FeedbackNm.scale_from_lbf(g), g);
        // 10 lbf -> 44.48 N.
        assert!((10.0 * SlaveForceUnit::Newton.scale() - 44.482_216_152_605).abs() < 1e-9);
        assert_eq!(SlaveForceUnit::Lbf.scale(), 1.0);
        // π rad/s -> 180 deg/s.
        assert!((core::f64::consts::PI * SlaveVelocityUnit::DegPerS.scale() - 180.0).abs() < 1e-9);
        assert_eq!(SlaveVelocityUnit::RadPerS.scale(), 1.0);
    }
}
