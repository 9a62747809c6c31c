//! `wall_contact`: position-force teleoperation against a stiff wall, the
//! classic demonstration that delayed contact chatters or goes unstable
//! without passivity control.
//!
//! - **Master**: a human model, a spring-damper pulling the master mass
//!   towards a reference that moves from 0 at a constant approach speed
//!   until it rests at a target beyond the wall,
//!   `F_h = k_h (x_ref(t) - x_m) - b_h v_m`; the mass feels `F_h` minus the
//!   reflected contact force: `m_m v_m' = F_h - f_fb - b_m v_m`.
//!   It sends its position and velocity.
//! - **Slave**: a PD position controller on the received (delayed) master
//!   position drives the slave mass into a unilateral spring-damper wall at
//!   `x_w`: `F_e = max(0, k_e (x_s - x_w) + b_e v_s)` while `x_s > x_w`.
//!   It sends the contact force back (converted N → lbf for the wire's
//!   `f_s_lbf`, and back to N at the master).
//!
//! Both sides step semi-implicit Euler with the force held over the step,
//! as in `two_mass_pd`. SI throughout; positions are metres carried in the
//! wire's vehicle-named `_rad` fields.
//!
//! # Passivity control: the ports and their power conjugates
//! - **Master port**, impedance causality (as the vehicle's master): the
//!   local velocity `v_m` in, the reflected contact force
//!   `f_mc = F_e(received)` out, positive resisting positive motion, so
//!   `f_mc v_m > 0` is power into the channel. `ptdpc::MasterPc` (PTDPC
//!   eq. 9 and 11, or TDPA) turns it into `f_fb = f_mc + f_pc`.
//! - **Slave port**, admittance causality (as the vehicle's slave): the
//!   received master velocity `v_sc` is the flow the channel delivers and
//!   the contact force `f_s = F_e` the effort the slave answers with, so
//!   `f_s v_sc > 0` is power out of the channel. `ptdpc::SlavePc` (PTDPC
//!   eq. 10 and 12 with `v_pc_gain`, or TDPA) gives `v_cmd = v_sc - dv`.
//!   The slave's PD tracks a position, so the correction is integrated into
//!   its reference, `x_cmd = x_m(received) - ∫ dv dt`, with `v_cmd` its rate:
//!   a correction held for one 1 ms step only would be 1000 times too
//!   small to act. The price is the classic TDPA position drift between
//!   master and slave (`x_cmd - x_m(received)`, in the rows), which the
//!   vehicle's position-commanded 5 Hz slave deliberately avoids.
//!   Master-side and slave-side energies are both physical joules.

use config::{Experiment, WallContactParams};
use ptdpc::{MasterPc, MasterPcInput, PcMode, SlavePc, SlavePcInput};
use serde::{Deserialize, Serialize};

use crate::hardware::mass::approach_reference_m;
use crate::hardware::{DEVICE_STALE, LINK_STALE, MassHardware, MassReading, SimMass};
use crate::ports::{CommandIn, CommandOut, FeedbackIn, FeedbackOut};
use crate::row::{Accumulate, Probes, Row, fraction};
use crate::watchdog::Watchdog;

/// Newtons per pound-force (exact by definition of the lbf).
pub const NEWTON_PER_LBF: f64 = 4.448_221_615_260_5;

/// The force limit applied, or 0 for a non-finite force.
fn limited(f: f64, limit: f64) -> f64 {
    if f.is_finite() {
        f.clamp(-limit, limit)
    } else {
        0.0
    }
}

/// Master side, one row per step.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct WallMasterRow {
    pub t_s: f64,
    /// The human's reference position (m).
    pub x_ref_m: f64,
    pub x_master_m: f64,
    pub v_master_m_s: f64,
    /// Force the human applies to the master (N).
    pub f_human_n: f64,
    /// Contact force as received from the slave (N), before the controller.
    pub f_contact_rx_n: f64,
    pub f_pc_n: f64,
    /// Force the master renders against the human, `f_contact_rx + f_pc` (N).
    pub f_feedback_n: f64,
    /// Observer before the controller acted (W for off/ptdpc, J for tdpa).
    pub po: f64,
    pub pc_active: u8,
    pub watchdog: u8,
    pub feedback_age_s: f64,
    pub e_in_j: f64,
    pub e_out_j: f64,
    pub e_dissipated_j: f64,
    pub e_remote_in_j: f64,
}

/// Slave side, one row per step.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct WallSlaveRow {
    pub t_s: f64,
    /// Master position and velocity as received (delayed).
    pub x_master_rx_m: f64,
    pub v_master_rx_m_s: f64,
    /// The PD's reference after the controller's integrated correction.
    pub x_cmd_m: f64,
    pub v_cmd_m_s: f64,
    pub x_slave_m: f64,
    pub v_slave_m_s: f64,
    /// PD force on the slave mass (N).
    pub f_pd_n: f64,
    /// Wall contact force (N, >= 0), the force sent back.
    pub f_contact_n: f64,
    /// `x_s - x_w` where positive, else 0 (m).
    pub penetration_m: f64,
    pub po: f64,
    /// Raw velocity correction V_PC (m/s), before the gain.
    pub v_pc_m_s: f64,
    pub pc_active: u8,
    pub watchdog: u8,
    pub command_age_s: f64,
    pub e_in_j: f64,
    pub e_out_j: f64,
    pub e_dissipated_j: f64,
    pub e_remote_in_j: f64,
}

impl Row for WallMasterRow {
    fn t_s(&self) -> f64 {
        self.t_s
    }
    fn watchdog(&self) -> u8 {
        self.watchdog
    }
}

impl Row for WallSlaveRow {
    fn t_s(&self) -> f64 {
        self.t_s
    }
    fn watchdog(&self) -> u8 {
        self.watchdog
    }
}

/// The master side on its mass ([`SimMass::with_hand`] by default: the
/// human model's hand on the master mass).
#[derive(Debug, Clone)]
pub struct WallMaster<M = SimMass> {
    p: WallContactParams,
    mass: M,
    /// The last valid reading's position, held while the mass gives none.
    held_x: f64,
    f_contact_n: f64,
    remote_energy_j: f64,
    pc: MasterPc,
    watchdog: Watchdog,
}

impl WallMaster {
    pub fn new(exp: &Experiment, mode: PcMode) -> Self {
        Self::with_hardware(SimMass::with_hand(&exp.wall_contact), exp, mode)
    }
}

impl<M: MassHardware> WallMaster<M> {
    /// This side on the mass `mass`.
    pub fn with_hardware(mass: M, exp: &Experiment, mode: PcMode) -> Self {
        Self {
            p: exp.wall_contact,
            mass,
            held_x: 0.0,
            f_contact_n: 0.0,
            remote_energy_j: 0.0,
            pc: MasterPc::new(mode, exp.master_pc),
            watchdog: Watchdog::feedback(&exp.runtime),
        }
    }

    pub fn mode(&self) -> PcMode {
        self.pc.mode()
    }

    pub fn hardware(&self) -> &M {
        &self.mass
    }

    pub fn hardware_mut(&mut self) -> &mut M {
        &mut self.mass
    }

    /// The human's reference at `t_s`: a ramp at the approach speed that
    /// stops at the target.
    pub fn reference_m(&self, t_s: f64) -> f64 {
        approach_reference_m(&self.p, t_s)
    }

    pub fn step(
        &mut self,
        t_s: f64,
        dt_s: f64,
        input: Option<&FeedbackIn>,
    ) -> (WallMasterRow, CommandOut) {
        if let Some(fb) = input {
            let f = fb.f_s_lbf * NEWTON_PER_LBF;
            if f.is_finite() {
                self.f_contact_n = f;
                self.watchdog.heard(t_s);
            }
            if fb.energy_in_j.is_finite() {
                self.remote_energy_j = fb.energy_in_j;
            }
        }
        let hold = self.watchdog.factor(t_s, dt_s);
        let reading = self.mass.read(t_s);
        let MassReading {
            x_m: x,
            v_m_s: v,
            external_n,
        } = MassReading::or_held(reading, &mut self.held_x);
        let x_ref = self.reference_m(t_s);
        // No hand sensor: the row says 0.
        let f_human = external_n.unwrap_or(0.0);
        let f_mc = hold * self.f_contact_n;
        let pc = self.pc.step(&MasterPcInput {
            v_m: v,
            f_mc,
            dt_s,
            remote_energy_in_j: self.remote_energy_j,
        });
        // The safe state: no force on a mass whose state is unknown.
        let f_feedback = if reading.is_some() {
            limited(pc.f_fb, self.p.force_limit_n)
        } else {
            0.0
        };
        // Positive feedback resists positive motion: it pushes towards -x.
        self.mass.write(-f_feedback, dt_s);
        let l = self.pc.ledger();
        let bits = (u8::from(self.watchdog.tripped()) * LINK_STALE)
            | (u8::from(reading.is_none()) * DEVICE_STALE);
        let tripped = bits != 0;
        let row = WallMasterRow {
            t_s,
            x_ref_m: x_ref,
            x_master_m: x,
            v_master_m_s: v,
            f_human_n: f_human,
            f_contact_rx_n: f_mc,
            f_pc_n: pc.f_pc,
            f_feedback_n: f_feedback,
            po: pc.po,
            pc_active: u8::from(pc.active),
            watchdog: bits,
            feedback_age_s: self.watchdog.age_s(t_s),
            e_in_j: l.in_j,
            e_out_j: l.out_j,
            e_dissipated_j: l.dissipated_j,
            e_remote_in_j: self.pc.remote_energy_in_j(),
        };
        let out = CommandOut {
            x_m_rad: x,
            v_m_rad_s: v,
            energy_in_j: pc.energy_in_j,
            watchdog: tripped,
            pc_active: pc.active,
        };
        (row, out)
    }
}

/// The slave side (PD position controller) on its mass
/// ([`SimMass::before_wall`] by default: the slave mass and the wall).
#[derive(Debug, Clone)]
pub struct WallSlave<M = SimMass> {
    p: WallContactParams,
    mass: M,
    /// The last valid reading's position, held while the mass gives none.
    held_x: f64,
    /// Newest command (x, v) and the master's input energy heard.
    cmd_x: f64,
    cmd_v: f64,
    remote_energy_j: f64,
    /// `-∫ dv dt`: the controller's integrated correction of the reference.
    offset_m: f64,
    /// The reference last tracked (held in the safe state).
    x_cmd: f64,
    pc: SlavePc,
    watchdog: Watchdog,
}

impl WallSlave {
    pub fn new(exp: &Experiment, mode: PcMode) -> Self {
        Self::with_hardware(SimMass::before_wall(&exp.wall_contact), exp, mode)
    }
}

impl<M: MassHardware> WallSlave<M> {
    /// This side on the mass `mass`.
    pub fn with_hardware(mass: M, exp: &Experiment, mode: PcMode) -> Self {
        Self {
            p: exp.wall_contact,
            mass,
            held_x: 0.0,
            cmd_x: 0.0,
            cmd_v: 0.0,
            remote_energy_j: 0.0,
            offset_m: 0.0,
            x_cmd: 0.0,
            pc: SlavePc::new(mode, exp.slave_pc),
            // As the vehicle's slave: hold at once, no ramp.
            watchdog: Watchdog::commands(&exp.runtime),
        }
    }

    pub fn mode(&self) -> PcMode {
        self.pc.mode()
    }

    pub fn hardware(&self) -> &M {
        &self.mass
    }

    pub fn hardware_mut(&mut self) -> &mut M {
        &mut self.mass
    }

    pub fn step(
        &mut self,
        t_s: f64,
        dt_s: f64,
        input: Option<&CommandIn>,
    ) -> (WallSlaveRow, FeedbackOut) {
        if let Some(c) = input {
            if c.x_m_rad.is_finite() && c.v_m_rad_s.is_finite() {
                self.cmd_x = c.x_m_rad;
                self.cmd_v = c.v_m_rad_s;
                self.watchdog.heard(t_s);
            }
            if c.energy_in_j.is_finite() {
                self.remote_energy_j = c.energy_in_j;
            }
        }
        let link_stale = self.watchdog.factor(t_s, dt_s) < 1.0;
        let reading = self.mass.read(t_s);
        let stale = link_stale || reading.is_none();
        let MassReading {
            x_m: x,
            v_m_s: v,
            external_n,
        } = MassReading::or_held(reading, &mut self.held_x);
        // The wall pushes back (towards -x); the contact force is its size.
        let f_contact = -external_n.unwrap_or(0.0);
        // Safe state: hold the last reference, zero flow, so the controller
        // cannot act on stale data.
        let v_sc = if stale { 0.0 } else { self.cmd_v };
        let pc = self.pc.step(&SlavePcInput {
            v_sc,
            f_s: f_contact,
            dt_s,
            remote_energy_in_j: self.remote_energy_j,
        });
        let v_cmd = pc.v_cmd;
        if !stale {
            // Exactly 0 when the controller did not act (v_cmd = v_sc).
            self.offset_m += (v_cmd - v_sc) * dt_s;
            self.x_cmd = self.cmd_x + self.offset_m;
        }
        let p = &self.p;
        let f_pd = if reading.is_some() {
            limited(
                p.slave_kp_n_m * (self.x_cmd - x) + p.slave_kd_n_s_m * (v_cmd - v),
                p.force_limit_n,
            )
        } else {
            0.0
        };
        self.mass.write(f_pd, dt_s);
        let l = self.pc.ledger();
        let row = WallSlaveRow {
            t_s,
            x_master_rx_m: self.cmd_x,
            v_master_rx_m_s: self.cmd_v,
            x_cmd_m: self.x_cmd,
            v_cmd_m_s: v_cmd,
            x_slave_m: x,
            v_slave_m_s: v,
            f_pd_n: f_pd,
            f_contact_n: f_contact,
            penetration_m: (x - p.wall_position_m).max(0.0),
            po: pc.po,
            v_pc_m_s: pc.v_pc,
            pc_active: u8::from(pc.active),
            watchdog: (u8::from(link_stale) * LINK_STALE)
                | (u8::from(reading.is_none()) * DEVICE_STALE),
            command_age_s: self.watchdog.age_s(t_s),
            e_in_j: l.in_j,
            e_out_j: l.out_j,
            e_dissipated_j: l.dissipated_j,
            e_remote_in_j: self.pc.remote_energy_in_j(),
        };
        let out = FeedbackOut {
            f_s_lbf: f_contact / NEWTON_PER_LBF,
            x_a_rad: x,
            v_a_rad_s: v,
            x_sc_rad: self.x_cmd,
            energy_in_j: pc.energy_in_j,
            watchdog: stale,
            pc_active: pc.active,
        };
        (row, out)
    }
}

/// Contact quality over the run and in its settled tail (the last 40 %).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct WallMetrics {
    /// First step in contact (s); NaN if the slave never reached the wall.
    pub first_contact_s: f64,
    /// Times contact was lost after it was first made (bounces).
    pub contact_losses: u64,
    /// The same, within the tail only.
    pub contact_losses_tail: u64,
    /// Fraction of the tail's slave steps in contact.
    pub contact_fraction_tail: f64,
    pub penetration_max_m: f64,
    pub penetration_tail_mean_m: f64,
    /// The force a rigid wall would return to the human's steady push,
    /// `k_h max(0, target - x_w)` (N): the scale contact forces are judged on.
    pub reference_force_n: f64,
    /// Contact force over the tail: mean and standard deviation, and the
    /// maximum over the run (N).
    pub contact_force_tail_mean_n: f64,
    pub contact_force_tail_std_n: f64,
    pub contact_force_max_n: f64,
    /// Tail standard deviation / reference force: the chatter (NaN without
    /// a reference force). Relative to the human's push rather than to the
    /// mean, which a controller that barely lets the slave press would make
    /// near zero and so any jitter look large.
    pub contact_force_oscillation: f64,
    /// Tail mean / reference force: how much of the push the wall returns
    /// (1 = transparent, 0 = the human feels nothing).
    pub contact_force_fidelity: f64,
    /// ∫ |F_h| dt (N s).
    pub human_effort_ns: f64,
    /// Master position error to the human's reference over the tail (m).
    pub master_tail_mean_m: f64,
    /// ∫ f_fb v_m dt: work the human and master put into the channel (J).
    pub master_port_in_j: f64,
    /// ∫ F_e v_cmd dt: work the channel did on the slave side (J).
    pub slave_port_out_j: f64,
    pub master_pc_dissipated_j: f64,
    pub slave_pc_dissipated_j: f64,
    /// master_port_in - slave_port_out: >= 0 for a passive channel.
    pub net_channel_j: f64,
    /// Largest TDPA/PTDPC reference drift |x_cmd - x_m(received)| (m).
    pub drift_max_m: f64,
    pub master_pc_active_fraction: f64,
    pub slave_pc_active_fraction: f64,
    pub master_watchdog_s: f64,
    pub slave_watchdog_s: f64,
    pub master_steps: u64,
    pub slave_steps: u64,
}

/// Accumulates [`WallMetrics`] without allocation.
#[derive(Debug, Clone, Copy)]
pub struct WallAccumulator {
    m: WallMetrics,
    reference_force_n: f64,
    tail_from_s: f64,
    in_contact: bool,
    contact_made: bool,
    tail_steps: u64,
    tail_contact: u64,
    tail_f_sum: f64,
    tail_f_sq: f64,
    tail_pen_sum: f64,
    tail_master_steps: u64,
    tail_master_sum: f64,
    master_active: u64,
    slave_active: u64,
}

impl WallAccumulator {
    pub fn new(exp: &Experiment) -> Self {
        let w = &exp.wall_contact;
        let reference_force_n =
            w.human_stiffness_n_m * (w.human_target_m - w.wall_position_m).max(0.0);
        Self {
            m: WallMetrics {
                first_contact_s: f64::NAN,
                reference_force_n,
                ..WallMetrics::default()
            },
            reference_force_n,
            tail_from_s: 0.6 * exp.duration_s,
            in_contact: false,
            contact_made: false,
            tail_steps: 0,
            tail_contact: 0,
            tail_f_sum: 0.0,
            tail_f_sq: 0.0,
            tail_pen_sum: 0.0,
            tail_master_steps: 0,
            tail_master_sum: 0.0,
            master_active: 0,
            slave_active: 0,
        }
    }
}

impl Accumulate<WallMasterRow, WallSlaveRow> for WallAccumulator {
    type Metrics = WallMetrics;

    fn on_master(&mut self, r: &WallMasterRow, dt_s: f64) {
        let m = &mut self.m;
        m.human_effort_ns += r.f_human_n.abs() * dt_s;
        m.master_port_in_j += r.f_feedback_n * r.v_master_m_s * dt_s;
        m.master_pc_dissipated_j += r.f_pc_n * r.v_master_m_s * dt_s;
        m.net_channel_j = m.master_port_in_j - m.slave_port_out_j;
        if r.t_s >= self.tail_from_s {
            self.tail_master_steps += 1;
            self.tail_master_sum += (r.x_ref_m - r.x_master_m).abs();
        }
        m.master_steps += 1;
        self.master_active += u64::from(r.pc_active);
        if r.watchdog != 0 {
            m.master_watchdog_s += dt_s;
        }
    }

    fn on_slave(&mut self, r: &WallSlaveRow, dt_s: f64) {
        let m = &mut self.m;
        let contact = r.penetration_m > 0.0;
        if contact && !self.contact_made {
            self.contact_made = true;
            m.first_contact_s = r.t_s;
        }
        let tail = r.t_s >= self.tail_from_s;
        if self.in_contact && !contact {
            m.contact_losses += 1;
            if tail {
                m.contact_losses_tail += 1;
            }
        }
        self.in_contact = contact;
        m.penetration_max_m = m.penetration_max_m.max(r.penetration_m);
        m.contact_force_max_n = m.contact_force_max_n.max(r.f_contact_n);
        m.drift_max_m = m.drift_max_m.max((r.x_cmd_m - r.x_master_rx_m).abs());
        if tail {
            self.tail_steps += 1;
            self.tail_contact += u64::from(contact);
            self.tail_f_sum += r.f_contact_n;
            self.tail_f_sq += r.f_contact_n * r.f_contact_n;
            self.tail_pen_sum += r.penetration_m;
        }
        m.slave_port_out_j += r.f_contact_n * r.v_cmd_m_s * dt_s;
        m.slave_pc_dissipated_j += r.f_contact_n * (r.v_master_rx_m_s - r.v_cmd_m_s) * dt_s;
        m.net_channel_j = m.master_port_in_j - m.slave_port_out_j;
        m.slave_steps += 1;
        self.slave_active += u64::from(r.pc_active);
        if r.watchdog != 0 {
            m.slave_watchdog_s += dt_s;
        }
    }

    fn finish(&self) -> WallMetrics {
        let mut m = self.m;
        let n = self.tail_steps as f64;
        let per_reference = |x: f64| {
            if self.reference_force_n > 0.0 {
                x / self.reference_force_n
            } else {
                f64::NAN
            }
        };
        if self.tail_steps > 0 {
            let mean = self.tail_f_sum / n;
            let var = (self.tail_f_sq / n - mean * mean).max(0.0);
            m.contact_force_tail_mean_n = mean;
            m.contact_force_tail_std_n = var.sqrt();
            m.penetration_tail_mean_m = self.tail_pen_sum / n;
            m.contact_fraction_tail = fraction(self.tail_contact, self.tail_steps);
        }
        m.contact_force_oscillation = per_reference(m.contact_force_tail_std_n);
        m.contact_force_fidelity = per_reference(m.contact_force_tail_mean_n);
        if self.tail_master_steps > 0 {
            m.master_tail_mean_m = self.tail_master_sum / self.tail_master_steps as f64;
        }
        m.master_pc_active_fraction = fraction(self.master_active, m.master_steps);
        m.slave_pc_active_fraction = fraction(self.slave_active, m.slave_steps);
        m
    }
}

impl Probes for WallMasterRow {
    const PROBES: [&'static str; 4] = ["po", "f_pc_n", "f_feedback_n", "x_master_m"];
    #[inline]
    fn probe_values(&self) -> [f64; 4] {
        [self.po, self.f_pc_n, self.f_feedback_n, self.x_master_m]
    }
}

impl Probes for WallSlaveRow {
    const PROBES: [&'static str; 4] = ["po", "v_pc_m_s", "f_contact_n", "x_slave_m"];
    #[inline]
    fn probe_values(&self) -> [f64; 4] {
        [self.po, self.v_pc_m_s, self.f_contact_n, self.x_slave_m]
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may unwrap (workspace rule)
mod tests {
    use super::*;

    fn preset() -> Experiment {
        Experiment::embedded("wall_contact").unwrap()
    }

    #[test]
    fn the_wall_pushes_back_only_when_touched_and_never_pulls() {
        let e = preset();
        let w = e.wall_contact;
        // The wall's force on the slave mass (the size of its push back).
        let contact_n = |x: f64, v: f64| {
            let mut m = SimMass::before_wall(&w).at(x, v);
            -m.read(0.0).unwrap().external_n.unwrap()
        };
        assert_eq!(contact_n(w.wall_position_m - 1e-3, 1.0), 0.0);
        let x = w.wall_position_m + 1e-3;
        let f = contact_n(x, 0.1);
        let depth = x - w.wall_position_m;
        assert_eq!(f, w.wall_stiffness_n_m * depth + w.wall_damping_n_s_m * 0.1);
        // Leaving fast: the damper would pull; a wall does not.
        assert_eq!(contact_n(w.wall_position_m + 1e-6, -10.0), 0.0);
    }

    #[test]
    fn the_contact_force_crosses_the_wire_in_lbf_and_returns_in_newton() {
        let e = preset();
        // The slave 2 mm into the wall.
        let w = e.wall_contact;
        let mass = SimMass::before_wall(&w).at(w.wall_position_m + 2e-3, 0.0);
        let mut s = WallSlave::with_hardware(mass, &e, PcMode::Off);
        let (row, out) = s.step(0.0, 1e-3, None);
        assert!(row.f_contact_n > 0.0);
        assert_eq!(out.f_s_lbf, row.f_contact_n / NEWTON_PER_LBF);
        let mut m = WallMaster::new(&e, PcMode::Off);
        let fb = FeedbackIn {
            f_s_lbf: out.f_s_lbf,
            ..FeedbackIn::default()
        };
        let (mrow, _) = m.step(0.0, 1e-3, Some(&fb));
        assert!((mrow.f_contact_rx_n - row.f_contact_n).abs() <= 1e-12 * row.f_contact_n);
        assert_eq!(mrow.f_feedback_n, mrow.f_contact_rx_n);
    }

    #[test]
    fn the_human_reference_ramps_to_the_target() {
        let e = preset();
        let m = WallMaster::new(&e, PcMode::Off);
        let w = e.wall_contact;
        assert_eq!(m.reference_m(0.0), 0.0);
        assert_eq!(m.reference_m(0.5), 0.5 * w.human_approach_speed_m_s);
        assert_eq!(m.reference_m(100.0), w.human_target_m);
    }

    #[test]
    fn off_leaves_the_reference_exactly_on_the_master_and_stale_commands_hold_it() {
        let e = preset();
        let mut s = WallSlave::new(&e, PcMode::Off);
        let c = CommandIn {
            x_m_rad: 0.03,
            v_m_rad_s: 0.2,
            energy_in_j: 0.0,
        };
        let (row, _) = s.step(0.0, 1e-3, Some(&c));
        assert_eq!((row.x_cmd_m, row.v_cmd_m_s), (0.03, 0.2));
        // Silence past the command timeout: the reference holds, the flow is 0.
        let late = e.runtime.command_timeout_s + 0.1;
        let (row, out) = s.step(late, 1e-3, None);
        assert_eq!((row.x_cmd_m, row.v_cmd_m_s, row.watchdog), (0.03, 0.0, 1));
        assert!(out.watchdog);
        // NaN commands are ignored.
        let bad = CommandIn {
            x_m_rad: f64::NAN,
            ..c
        };
        let (row, _) = s.step(late + 1e-3, 1e-3, Some(&bad));
        assert_eq!(row.x_master_rx_m, 0.03);
        assert!(row.f_pd_n.is_finite());
    }

    #[test]
    fn metrics_count_bounces_and_judge_the_tail_against_the_push() {
        let e = preset()
            .with_overrides(&[("experiment.duration_s".into(), "1".into())])
            .unwrap();
        let mut acc = WallAccumulator::new(&e);
        let w = e.wall_contact;
        let f_ref = w.human_stiffness_n_m * (w.human_target_m - w.wall_position_m);
        for k in 0..1000 {
            let t = k as f64 * 1e-3;
            // Two bounces before the tail (t >= 0.6), steady contact in it.
            let touching = t >= 0.1 && !(0.2..0.25).contains(&t) && !(0.3..0.35).contains(&t);
            let f = if touching { f_ref } else { 0.0 };
            acc.on_slave(
                &WallSlaveRow {
                    t_s: t,
                    f_contact_n: f,
                    penetration_m: if touching {
                        f / w.wall_stiffness_n_m
                    } else {
                        0.0
                    },
                    ..WallSlaveRow::default()
                },
                1e-3,
            );
        }
        let m = acc.finish();
        assert_eq!(m.first_contact_s, 0.1);
        assert_eq!((m.contact_losses, m.contact_losses_tail), (2, 0));
        assert_eq!(m.contact_fraction_tail, 1.0);
        assert_eq!(m.reference_force_n, f_ref);
        assert!(
            m.contact_force_oscillation < 1e-9 && (m.contact_force_fidelity - 1.0).abs() < 1e-12
        );
    }
}
