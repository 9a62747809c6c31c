//! The paper's performance metrics and an energy audit of the channel,
//! accumulated row by row so the simulator and the real-time processes
//! compute them identically.
//!
//! All energies are master-side joules: the wheel torque (Nm) times the wheel
//! velocity (rad/s). The slave's port power is mapped onto that scale through
//! the force-reflection gain and the steering ratio, so "energy in" at the
//! master and "energy out" at the slave are comparable and their difference
//! is what the channel stored, dissipated, or (if negative) generated.

use super::rows::{MasterRow, SlaveRow};
use serde::Serialize;

#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct ChannelEnergyJ {
    /// ∫ f_fb·v_m dt: work the operator and wheel put into the channel.
    pub master_port_in_j: f64,
    /// ∫ F_s·v_cmd dt (mapped to master joules): work the channel did on the vehicle.
    pub slave_port_out_j: f64,
    /// ∫ f_pc·v_m dt: energy the master controller removed.
    pub master_pc_dissipated_j: f64,
    /// ∫ F_s·(v_sc − v_cmd) dt (mapped): energy the slave controller removed.
    pub slave_pc_dissipated_j: f64,
    /// master_port_in − slave_port_out: ≥ 0 for a passive channel.
    pub net_channel_j: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct Metrics {
    /// ∫|F_h| dt (Nms). Paper: 3.45 off, 2.96 with PC.
    pub human_effort_nms: f64,
    /// ∫|x_sc − x_d| dt (rad s). Paper: 0.04975 off, 0.0417 with PC.
    pub iae_command_rad_s: f64,
    /// ∫|x_sc_without_pc − x_d| dt (rad s). Paper: 0.04655 with PC.
    pub iae_command_without_pc_rad_s: f64,
    /// ∫|x_a − x_d| dt (rad s).
    pub iae_actual_rad_s: f64,
    /// ∫|x_m − x_hd| dt (rad s): how well the wheel still tracks the reference.
    pub iae_wheel_rad_s: f64,
    /// ∫|x_hd| dt (rad s): the reference's own size, to normalise iae_wheel.
    pub reference_abs_rad_s: f64,
    pub channel_energy_j: ChannelEnergyJ,
    /// Fraction of steps on which each controller acted.
    pub master_pc_active_fraction: f64,
    pub slave_pc_active_fraction: f64,
    /// Seconds each watchdog held its side in the safe state.
    pub master_watchdog_s: f64,
    pub slave_watchdog_s: f64,
    pub master_steps: u64,
    pub slave_steps: u64,
}

/// Accumulates [`Metrics`] from telemetry rows; no allocation.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MetricsAccumulator {
    m: Metrics,
    master_active: u64,
    slave_active: u64,
    feedback_gain_nm_per_lbf: f64,
    steering_ratio: f64,
    master_nm_per_obs: f64,
}

impl MetricsAccumulator {
    pub fn new(units: &crate::UnitMap, feedback_gain_nm_per_lbf: f64, steering_ratio: f64) -> Self {
        Self {
            feedback_gain_nm_per_lbf,
            steering_ratio,
            master_nm_per_obs: units.master_nm_per_obs,
            ..Self::default()
        }
    }

    #[inline]
    pub fn on_master(&mut self, r: &MasterRow, dt_s: f64) {
        let m = &mut self.m;
        m.human_effort_nms += r.f_h_nm.abs() * dt_s;
        m.iae_wheel_rad_s += (r.x_m_rad - r.x_hd_rad).abs() * dt_s;
        m.reference_abs_rad_s += r.x_hd_rad.abs() * dt_s;
        let e = &mut m.channel_energy_j;
        e.master_port_in_j += r.f_fb * self.master_nm_per_obs * r.v_m_rad_s * dt_s;
        e.master_pc_dissipated_j += r.f_pc * self.master_nm_per_obs * r.v_m_rad_s * dt_s;
        e.net_channel_j = e.master_port_in_j - e.slave_port_out_j;
        m.master_steps += 1;
        self.master_active += u64::from(r.pc_active);
        if r.watchdog != 0 {
            m.master_watchdog_s += dt_s;
        }
    }

    pub fn on_slave(&mut self, r: &SlaveRow, dt_s: f64) {
        let m = &mut self.m;
        m.iae_command_rad_s += (r.x_sc_rad - r.x_d_rad).abs() * dt_s;
        m.iae_command_without_pc_rad_s += (r.x_sc_without_pc_rad - r.x_d_rad).abs() * dt_s;
        m.iae_actual_rad_s += (r.x_a_rad - r.x_d_rad).abs() * dt_s;
        // Slave port power in wheel joules: the wheel feels gain·F_s while the
        // vehicle moves at v / ratio of the wheel's velocity.
        let to_master = self.feedback_gain_nm_per_lbf / self.steering_ratio;
        let e = &mut m.channel_energy_j;
        e.slave_port_out_j += r.wheel_force_lbf * r.v_cmd_rad_s * to_master * dt_s;
        e.slave_pc_dissipated_j +=
            r.wheel_force_lbf * (r.v_sc_rad_s - r.v_cmd_rad_s) * to_master * dt_s;
        e.net_channel_j = e.master_port_in_j - e.slave_port_out_j;
        m.slave_steps += 1;
        self.slave_active += u64::from(r.pc_active);
        if r.watchdog != 0 {
            m.slave_watchdog_s += dt_s;
        }
    }

    pub fn finish(&self) -> Metrics {
        let mut m = self.m;
        m.master_pc_active_fraction = ratio(self.master_active, m.master_steps);
        m.slave_pc_active_fraction = ratio(self.slave_active, m.slave_steps);
        m
    }
}

fn ratio(n: u64, d: u64) -> f64 {
    crate::row::fraction(n, d)
}

impl crate::row::Accumulate<MasterRow, SlaveRow> for MetricsAccumulator {
    type Metrics = Metrics;
    fn on_master(&mut self, r: &MasterRow, dt_s: f64) {
        MetricsAccumulator::on_master(self, r, dt_s);
    }
    fn on_slave(&mut self, r: &SlaveRow, dt_s: f64) {
        MetricsAccumulator::on_slave(self, r, dt_s);
    }
    fn finish(&self) -> Metrics {
        MetricsAccumulator::finish(self)
    }
}
