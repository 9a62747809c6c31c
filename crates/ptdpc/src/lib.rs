//! Passivity observers and controllers for the delayed bilateral two-port.
//!
//! Three modes share one interface so a run can switch between them:
//! - [`PcMode::Ptdpc`]: the paper's power-based PTDPC. Master observer eq. 9 with
//!   impedance causality and force controller eq. 11; slave observer eq. 10 with
//!   admittance causality and velocity controller eq. 12.
//! - [`PcMode::Tdpa`]: classic energy-based time-domain passivity for a delayed
//!   two-port: each side integrates its input and output energy, sends its input
//!   energy with its samples, and the other side dissipates whatever output
//!   energy exceeds the remote input energy it has heard of.
//! - [`PcMode::Off`]: observers still run (so telemetry shows what they would
//!   have seen), controllers never act.
//!
//! Units are the caller's: the observers see force and velocity in whatever
//! units the config's unit reading chooses, and `b` is in those units.
//!
//! # Sign conventions
//! - Master ([`MasterPc`], impedance causality): `v_m` is the local wheel
//!   velocity, `f_mc` the received (delayed) feedback force; positive `f_mc`
//!   resists positive `v_m`. The wheel renders `f_fb = f_mc + f_pc`.
//! - Slave ([`SlavePc`], admittance causality): `f_s` is the measured force
//!   (positive resists positive motion), `v_sc` the received commanded
//!   velocity. The steering is commanded `v_cmd = v_sc − v_pc_gain·v_pc`.
//! - Every correction opposes the motion: `f_pc·v_m ≥ 0`, `f_s·(v_sc − v_cmd) ≥ 0`.
//!   `dissipated_j` integrates that controller power.
//! - Port power for the energy bookkeeping is positive into the channel:
//!   `f_mc·v_m` at the master, `−f_s·v_sc` at the slave. Its positive part is
//!   the port's `energy_in_j`, which the caller sends to the other side.
//!
//! # Robustness
//! Steps never allocate, never panic and return finite numbers for finite
//! inputs: signals are clamped to ±1e100, `b` to `[1e-50, 1e50]`, `dt_s` to
//! `[0, 1e6]`, corrections saturate at ±1e150 and cumulative energies at
//! 1e300. A non-finite input is taken as 0 and that step does not act. A `b`
//! that is not positive and finite disables the power observer (po = 0).
//!
//! # Example
//! ```
//! use ptdpc::{MasterPc, MasterPcInput, MasterPcParams, PcMode};
//!
//! let mut pc = MasterPc::new(PcMode::Ptdpc, MasterPcParams { b: 80.0, min_velocity: 1e-3 });
//! // The delayed force pulls along the motion: the channel is active.
//! let out = pc.step(&MasterPcInput { v_m: 0.5, f_mc: -10.0, dt_s: 1e-3, remote_energy_in_j: 0.0 });
//! assert!(out.po < 0.0 && out.active);
//! // The correction cancels the observed power exactly, and opposes the motion.
//! assert!((out.po + out.f_pc * 0.5).abs() < 1e-12);
//! assert!(out.f_pc > 0.0);
//! assert_eq!(out.f_fb, -10.0 + out.f_pc);
//! ```
#![cfg_attr(not(test), no_std)]

mod energy;
mod master;
mod num;
mod observer;
mod slave;

pub use energy::EnergyLedger;
pub use master::{MasterPc, MasterPcInput, MasterPcOutput};
pub use observer::{master_observer_w, slave_observer_w};
pub use slave::{SlavePc, SlavePcInput, SlavePcOutput};

#[cfg(test)]
mod tests;

/// Which passivity scheme acts on the channel: the one mode type of the
/// workspace (config, results, reports, flags). Its wire form is
/// `protocol::WirePcMode`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum PcMode {
    Off,
    Ptdpc,
    Tdpa,
}

names::names!(PcMode { Off => "off", Ptdpc => "ptdpc", Tdpa => "tdpa" });
#[cfg(feature = "serde")]
names::names!(@serde PcMode);
#[cfg(feature = "clap")]
names::names!(@clap PcMode);

/// Master side (impedance causality: velocity in, force out).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MasterPcParams {
    /// Wave impedance b of eq. 9 (force per velocity in the observer's units). Paper: 80.
    pub b: f64,
    /// Singularity guard of eq. 11: below this |v_m| the controller stays off.
    pub min_velocity: f64,
}

/// Slave side (admittance causality: force in, velocity out).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SlavePcParams {
    /// Wave impedance b of eq. 10. Paper: 5.
    pub b: f64,
    /// Singularity guard of eq. 12: below this |F_s| the controller stays off.
    pub min_force: f64,
    /// Gain applied to V_PC before it alters the command (Ptdpc only; Tdpa
    /// dissipates exactly its energy deficit). Paper: 2.
    pub v_pc_gain: f64,
}
