//! `two_mass_pd`: two equal masses coupled by a PD controller acting on the
//! delayed position/velocity difference, the classic benchmark whose
//! critical delay is known analytically (`crates/analysis`).
//!
//! Each side, every period `h`, computes from its own state `x[k], v[k]` and
//! the newest state received from the other side (`x_r, v_r`: sent `N` steps
//! ago when the delay is `N h`)
//!
//! `F[k] = Kp (x_r - x[k]) + Kd (v_r - v[k])`,
//!
//! holds it over the step and integrates semi-implicitly,
//! `v[k+1] = v[k] + h (F[k] - b v[k]) / m`, `x[k+1] = x[k] + h v[k+1]`,
//! and sends `x[k], v[k]` (the state the force was computed from). This is
//! exactly the sampled loop of `analysis::discrete`, so the simulator's
//! boundary and the sampled prediction can be compared step for step.
//! Before the first sample arrives the other side is taken at its initial
//! state (both sides know the config), i.e. the history is the rest state.
//!
//! Units: translational SI. Positions are metres and velocities m/s; on the
//! wire they travel in the vehicle-named fields (`x_m_rad`, `x_a_rad`, ...)
//! unchanged. The feedback's force field (lbf) is not used (0): the master
//! computes its own coupling force from the slave's state.
//!
//! # Passivity control
//! Both ports are impedance-causal: each side's device takes its own
//! velocity and gets a coupling force. The port's power conjugates are the
//! local velocity `v` and the coupling force the device resists,
//! `f_port = -F = Kp (x - x_r) + Kd (v - v_r)` (positive resists positive
//! motion), so `f_port v > 0` is power into the channel (the channel is
//! everything between the two masses: both PD controllers and both delays).
//! Both sides therefore run the impedance-causality controller of
//! `ptdpc::MasterPc` with `[ptdpc.master]`'s `b` and velocity guard: PTDPC
//! eq. 9 with the force correction eq. 11, or energy TDPA; eq. 10/12
//! (admittance causality) has no port here. The mass gets
//! `-(f_port + f_pc)`, saturated at the force limit.

use config::{Experiment, TwoMassPdParams};
use ptdpc::{MasterPc, MasterPcInput, PcMode};
use serde::{Deserialize, Serialize};

use crate::hardware::{DEVICE_STALE, LINK_STALE, MassHardware, MassReading, SimMass};
use crate::ports::{CommandIn, CommandOut, FeedbackIn, FeedbackOut};
use crate::row::{Accumulate, Probes, Row, fraction};
use crate::watchdog::Watchdog;

/// One side of the coupled pair; the master and the slave differ only in
/// which sample they take and give. The mass is its hardware.
#[derive(Debug, Clone)]
struct Body<M> {
    p: TwoMassPdParams,
    mass: M,
    /// The last valid reading's position, held while the mass gives none.
    held_x: f64,
    /// The other side's newest state (its initial state until one arrives).
    remote_x: f64,
    remote_v: f64,
    remote_energy_j: f64,
    pc: MasterPc,
    watchdog: Watchdog,
}

/// What one side's step computed (before it advanced its state).
#[derive(Debug, Clone, Copy)]
struct Stepped {
    x: f64,
    v: f64,
    f_port: f64,
    f_pc: f64,
    f_applied: f64,
    po: f64,
    active: bool,
    saturated: bool,
    energy_in_j: f64,
    /// The mass gave no valid reading: no force.
    no_reading: bool,
}

impl<M: MassHardware> Body<M> {
    fn new(
        exp: &Experiment,
        mode: PcMode,
        mass: M,
        remote: (f64, f64),
        watchdog: Watchdog,
    ) -> Self {
        Self {
            p: exp.two_mass_pd,
            mass,
            held_x: 0.0,
            remote_x: remote.0,
            remote_v: remote.1,
            remote_energy_j: 0.0,
            pc: MasterPc::new(mode, exp.master_pc),
            watchdog,
        }
    }

    /// A received state; a non-finite one is ignored (the last is held).
    fn hear(&mut self, t_s: f64, x: f64, v: f64, energy_j: f64) {
        if x.is_finite() && v.is_finite() {
            self.remote_x = x;
            self.remote_v = v;
            self.watchdog.heard(t_s);
        }
        if energy_j.is_finite() {
            self.remote_energy_j = energy_j;
        }
    }

    fn step(&mut self, t_s: f64, dt_s: f64) -> Stepped {
        let p = &self.p;
        let hold = self.watchdog.factor(t_s, dt_s);
        let reading = self.mass.read(t_s);
        let MassReading {
            x_m: x, v_m_s: v, ..
        } = MassReading::or_held(reading, &mut self.held_x);
        let f_port = hold * (p.kp_n_m * (x - self.remote_x) + p.kd_n_s_m * (v - self.remote_v));
        let pc = self.pc.step(&MasterPcInput {
            v_m: v,
            f_mc: f_port,
            dt_s,
            remote_energy_in_j: self.remote_energy_j,
        });
        // No reading: no force on a mass whose state is unknown.
        let wanted = if reading.is_some() { -pc.f_fb } else { 0.0 };
        let f_applied = self.mass.write(wanted, dt_s);
        let saturated = f_applied != wanted;
        Stepped {
            x,
            v,
            f_port,
            f_pc: pc.f_pc,
            f_applied,
            po: pc.po,
            active: pc.active,
            saturated,
            energy_in_j: pc.energy_in_j,
            no_reading: reading.is_none(),
        }
    }

    /// The rows' `watchdog` bits (`crate::hardware`).
    fn watchdog_bits(&self, s: &Stepped) -> u8 {
        (u8::from(self.watchdog.tripped()) * LINK_STALE) | (u8::from(s.no_reading) * DEVICE_STALE)
    }

    fn ledger(&self) -> (f64, f64, f64, f64) {
        let l = self.pc.ledger();
        (
            l.in_j,
            l.out_j,
            l.dissipated_j,
            self.pc.remote_energy_in_j(),
        )
    }
}

/// Master side, one row per step.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct TwoMassMasterRow {
    pub t_s: f64,
    pub x_master_m: f64,
    pub v_master_m_s: f64,
    /// The slave's state the coupling used (as received, delayed).
    pub x_slave_rx_m: f64,
    pub v_slave_rx_m_s: f64,
    /// Coupling force the master resists, `Kp (x_m - x_s,rx) + Kd (v_m - v_s,rx)` (N).
    pub f_port_n: f64,
    /// Passivity controller's correction (N), same sign convention.
    pub f_pc_n: f64,
    /// Force applied to the mass, `-(f_port + f_pc)` saturated (N).
    pub f_applied_n: f64,
    /// Observer before the controller acted (W for off/ptdpc, J for tdpa).
    pub po: f64,
    pub pc_active: u8,
    pub saturated: u8,
    pub watchdog: u8,
    pub feedback_age_s: f64,
    /// The port's cumulative energies after the step (J): into the channel,
    /// out of it, removed by the controller, and the slave's input heard.
    pub e_in_j: f64,
    pub e_out_j: f64,
    pub e_dissipated_j: f64,
    pub e_remote_in_j: f64,
}

/// Slave side, one row per step (the mirror of [`TwoMassMasterRow`]).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct TwoMassSlaveRow {
    pub t_s: f64,
    pub x_slave_m: f64,
    pub v_slave_m_s: f64,
    pub x_master_rx_m: f64,
    pub v_master_rx_m_s: f64,
    pub f_port_n: f64,
    pub f_pc_n: f64,
    pub f_applied_n: f64,
    pub po: f64,
    pub pc_active: u8,
    pub saturated: u8,
    pub watchdog: u8,
    pub command_age_s: f64,
    pub e_in_j: f64,
    pub e_out_j: f64,
    pub e_dissipated_j: f64,
    pub e_remote_in_j: f64,
}

impl Row for TwoMassMasterRow {
    fn t_s(&self) -> f64 {
        self.t_s
    }
    fn watchdog(&self) -> u8 {
        self.watchdog
    }
}

impl Row for TwoMassSlaveRow {
    fn t_s(&self) -> f64 {
        self.t_s
    }
    fn watchdog(&self) -> u8 {
        self.watchdog
    }
}

/// The master side, on its mass ([`SimMass`] by default).
#[derive(Debug, Clone)]
pub struct TwoMassMaster<M = SimMass>(Body<M>);

/// The slave side, on its mass.
#[derive(Debug, Clone)]
pub struct TwoMassSlave<M = SimMass>(Body<M>);

impl TwoMassMaster {
    /// The simulated master mass of `exp`.
    pub fn new(exp: &Experiment, mode: PcMode) -> Self {
        let p = &exp.two_mass_pd;
        Self::with_hardware(SimMass::new(p, p.x0_master_m, p.v0_master_m_s), exp, mode)
    }
}

impl<M: MassHardware> TwoMassMaster<M> {
    /// This side on the mass `mass`.
    pub fn with_hardware(mass: M, exp: &Experiment, mode: PcMode) -> Self {
        let p = &exp.two_mass_pd;
        Self(Body::new(
            exp,
            mode,
            mass,
            (p.x0_slave_m, p.v0_slave_m_s),
            Watchdog::feedback(&exp.runtime),
        ))
    }

    pub fn hardware(&self) -> &M {
        &self.0.mass
    }

    pub fn hardware_mut(&mut self) -> &mut M {
        &mut self.0.mass
    }

    pub fn mode(&self) -> PcMode {
        self.0.pc.mode()
    }

    pub fn step(
        &mut self,
        t_s: f64,
        dt_s: f64,
        input: Option<&FeedbackIn>,
    ) -> (TwoMassMasterRow, CommandOut) {
        let b = &mut self.0;
        if let Some(fb) = input {
            b.hear(t_s, fb.x_a_rad, fb.v_a_rad_s, fb.energy_in_j);
        }
        let (rx, rv) = (b.remote_x, b.remote_v);
        let s = b.step(t_s, dt_s);
        let (e_in, e_out, e_dis, e_rem) = b.ledger();
        let bits = b.watchdog_bits(&s);
        let tripped = bits != 0;
        let row = TwoMassMasterRow {
            t_s,
            x_master_m: s.x,
            v_master_m_s: s.v,
            x_slave_rx_m: rx,
            v_slave_rx_m_s: rv,
            f_port_n: s.f_port,
            f_pc_n: s.f_pc,
            f_applied_n: s.f_applied,
            po: s.po,
            pc_active: u8::from(s.active),
            saturated: u8::from(s.saturated),
            watchdog: bits,
            feedback_age_s: b.watchdog.age_s(t_s),
            e_in_j: e_in,
            e_out_j: e_out,
            e_dissipated_j: e_dis,
            e_remote_in_j: e_rem,
        };
        let out = CommandOut {
            x_m_rad: s.x,
            v_m_rad_s: s.v,
            energy_in_j: s.energy_in_j,
            watchdog: tripped,
            pc_active: s.active,
        };
        (row, out)
    }
}

impl TwoMassSlave {
    /// The simulated slave mass of `exp`.
    pub fn new(exp: &Experiment, mode: PcMode) -> Self {
        let p = &exp.two_mass_pd;
        Self::with_hardware(SimMass::new(p, p.x0_slave_m, p.v0_slave_m_s), exp, mode)
    }
}

impl<M: MassHardware> TwoMassSlave<M> {
    /// This side on the mass `mass`.
    pub fn with_hardware(mass: M, exp: &Experiment, mode: PcMode) -> Self {
        let p = &exp.two_mass_pd;
        // The slave has no ramp: like the vehicle's, it lets go at once.
        Self(Body::new(
            exp,
            mode,
            mass,
            (p.x0_master_m, p.v0_master_m_s),
            Watchdog::commands(&exp.runtime),
        ))
    }

    pub fn hardware(&self) -> &M {
        &self.0.mass
    }

    pub fn hardware_mut(&mut self) -> &mut M {
        &mut self.0.mass
    }

    pub fn mode(&self) -> PcMode {
        self.0.pc.mode()
    }

    pub fn step(
        &mut self,
        t_s: f64,
        dt_s: f64,
        input: Option<&CommandIn>,
    ) -> (TwoMassSlaveRow, FeedbackOut) {
        let b = &mut self.0;
        if let Some(c) = input {
            b.hear(t_s, c.x_m_rad, c.v_m_rad_s, c.energy_in_j);
        }
        let (rx, rv) = (b.remote_x, b.remote_v);
        let s = b.step(t_s, dt_s);
        let (e_in, e_out, e_dis, e_rem) = b.ledger();
        let bits = b.watchdog_bits(&s);
        let tripped = bits != 0;
        let row = TwoMassSlaveRow {
            t_s,
            x_slave_m: s.x,
            v_slave_m_s: s.v,
            x_master_rx_m: rx,
            v_master_rx_m_s: rv,
            f_port_n: s.f_port,
            f_pc_n: s.f_pc,
            f_applied_n: s.f_applied,
            po: s.po,
            pc_active: u8::from(s.active),
            saturated: u8::from(s.saturated),
            watchdog: bits,
            command_age_s: b.watchdog.age_s(t_s),
            e_in_j: e_in,
            e_out_j: e_out,
            e_dissipated_j: e_dis,
            e_remote_in_j: e_rem,
        };
        let out = FeedbackOut {
            f_s_lbf: 0.0,
            x_a_rad: s.x,
            v_a_rad_s: s.v,
            x_sc_rad: rx,
            energy_in_j: s.energy_in_j,
            watchdog: tripped,
            pc_active: s.active,
        };
        (row, out)
    }
}

/// The oscillation envelope of each mode in two late windows of the run,
/// and the energy audit of both ports.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct TwoMassMetrics {
    /// Largest `|x_m - x_s|` over the run (m).
    pub peak_difference_m: f64,
    /// Largest mode velocity `|v_m - v_s|` (difference) and `|v_m + v_s|`
    /// (sum) in the third quarter and the last quarter of the run (m/s).
    /// Velocities, not positions: the sum mode's rigid-body offset has no
    /// velocity, so only the oscillation is measured.
    pub difference_envelope_q3_m_s: f64,
    pub difference_envelope_q4_m_s: f64,
    pub sum_envelope_q3_m_s: f64,
    pub sum_envelope_q4_m_s: f64,
    /// Largest mode velocity over the whole run (m/s).
    pub difference_peak_m_s: f64,
    pub sum_peak_m_s: f64,
    /// q4 / q3 per mode: > 1 the oscillation grows. 0 when the mode has
    /// settled: its last-quarter envelope is below [`SETTLED`] of its peak,
    /// where what is left is rounding, whose ratio means nothing.
    pub difference_growth: f64,
    pub sum_growth: f64,
    /// Energy of the undelayed coupled pair, `m (v_m^2 + v_s^2) / 2 + Kp (x_m - x_s)^2 / 2`:
    /// at the start, its maximum, and at the end (J).
    pub energy_initial_j: f64,
    pub energy_max_j: f64,
    pub energy_final_j: f64,
    /// ∫ (f_port + f_pc) v dt per port: work each mass put into the
    /// channel (negative: the channel drove the mass) (J).
    pub master_port_in_j: f64,
    pub slave_port_in_j: f64,
    pub master_pc_dissipated_j: f64,
    pub slave_pc_dissipated_j: f64,
    /// master_port_in + slave_port_in: >= 0 for a passive channel.
    pub channel_absorbed_j: f64,
    pub master_pc_active_fraction: f64,
    pub slave_pc_active_fraction: f64,
    /// Steps on which the coupling force hit the actuator limit.
    pub saturated_steps: u64,
    pub master_watchdog_s: f64,
    pub slave_watchdog_s: f64,
    pub master_steps: u64,
    pub slave_steps: u64,
}

/// Accumulates [`TwoMassMetrics`]; pairs the slave's and the master's rows
/// of one instant for the modes (rows fed in the simulator's order).
#[derive(Debug, Clone, Copy)]
pub struct TwoMassAccumulator {
    m: TwoMassMetrics,
    mass_kg: f64,
    kp_n_m: f64,
    q3_s: f64,
    q4_s: f64,
    /// The slave's newest row: (t, x, v).
    slave: Option<(f64, f64, f64)>,
    paired: bool,
    master_active: u64,
    slave_active: u64,
}

impl TwoMassAccumulator {
    pub fn new(exp: &Experiment) -> Self {
        let d = exp.duration_s;
        Self {
            m: TwoMassMetrics::default(),
            mass_kg: exp.two_mass_pd.mass_kg,
            kp_n_m: exp.two_mass_pd.kp_n_m,
            q3_s: 0.5 * d,
            q4_s: 0.75 * d,
            slave: None,
            paired: false,
            master_active: 0,
            slave_active: 0,
        }
    }

    fn pair(&mut self, t: f64, xm: f64, vm: f64, xs: f64, vs: f64) {
        let m = &mut self.m;
        let d = xm - xs;
        let e = 0.5 * self.mass_kg * (vm * vm + vs * vs) + 0.5 * self.kp_n_m * d * d;
        if !self.paired {
            m.energy_initial_j = e;
            self.paired = true;
        }
        m.energy_max_j = m.energy_max_j.max(e);
        m.energy_final_j = e;
        m.peak_difference_m = m.peak_difference_m.max(d.abs());
        let (ud, us) = ((vm - vs).abs(), (vm + vs).abs());
        m.difference_peak_m_s = m.difference_peak_m_s.max(ud);
        m.sum_peak_m_s = m.sum_peak_m_s.max(us);
        if t >= self.q4_s {
            m.difference_envelope_q4_m_s = m.difference_envelope_q4_m_s.max(ud);
            m.sum_envelope_q4_m_s = m.sum_envelope_q4_m_s.max(us);
        } else if t >= self.q3_s {
            m.difference_envelope_q3_m_s = m.difference_envelope_q3_m_s.max(ud);
            m.sum_envelope_q3_m_s = m.sum_envelope_q3_m_s.max(us);
        }
    }
}

/// A mode whose last-quarter envelope is below this fraction of its peak
/// over the run has settled: 1e-9 is far below any oscillation a run of
/// this length leaves growing or decaying at the rates near the boundary
/// (there the envelope stays of the order of its peak), and far above the
/// rounding (~1e-16 of the state) a decayed mode ends at.
pub const SETTLED: f64 = 1e-9;

/// `late / early`; 0 when the late envelope is at or below `SETTLED` of the
/// mode's peak (settled, including a mode that never moved), infinite when
/// only the late one moved.
pub fn growth(early: f64, late: f64, peak: f64) -> f64 {
    if late <= SETTLED * peak {
        0.0
    } else {
        late / early
    }
}

impl Accumulate<TwoMassMasterRow, TwoMassSlaveRow> for TwoMassAccumulator {
    type Metrics = TwoMassMetrics;

    fn on_master(&mut self, r: &TwoMassMasterRow, dt_s: f64) {
        if let Some((t, xs, vs)) = self.slave
            && t == r.t_s
        {
            self.pair(r.t_s, r.x_master_m, r.v_master_m_s, xs, vs);
        }
        let m = &mut self.m;
        m.master_port_in_j += (r.f_port_n + r.f_pc_n) * r.v_master_m_s * dt_s;
        m.master_pc_dissipated_j += r.f_pc_n * r.v_master_m_s * dt_s;
        m.channel_absorbed_j = m.master_port_in_j + m.slave_port_in_j;
        m.saturated_steps += u64::from(r.saturated);
        m.master_steps += 1;
        self.master_active += u64::from(r.pc_active);
        if r.watchdog != 0 {
            m.master_watchdog_s += dt_s;
        }
    }

    fn on_slave(&mut self, r: &TwoMassSlaveRow, dt_s: f64) {
        self.slave = Some((r.t_s, r.x_slave_m, r.v_slave_m_s));
        let m = &mut self.m;
        m.slave_port_in_j += (r.f_port_n + r.f_pc_n) * r.v_slave_m_s * dt_s;
        m.slave_pc_dissipated_j += r.f_pc_n * r.v_slave_m_s * dt_s;
        m.channel_absorbed_j = m.master_port_in_j + m.slave_port_in_j;
        m.saturated_steps += u64::from(r.saturated);
        m.slave_steps += 1;
        self.slave_active += u64::from(r.pc_active);
        if r.watchdog != 0 {
            m.slave_watchdog_s += dt_s;
        }
    }

    fn finish(&self) -> TwoMassMetrics {
        let mut m = self.m;
        m.difference_growth = growth(
            m.difference_envelope_q3_m_s,
            m.difference_envelope_q4_m_s,
            m.difference_peak_m_s,
        );
        m.sum_growth = growth(m.sum_envelope_q3_m_s, m.sum_envelope_q4_m_s, m.sum_peak_m_s);
        m.master_pc_active_fraction = fraction(self.master_active, m.master_steps);
        m.slave_pc_active_fraction = fraction(self.slave_active, m.slave_steps);
        m
    }
}

impl Probes for TwoMassMasterRow {
    const PROBES: [&'static str; 4] = ["po", "f_pc_n", "f_applied_n", "x_master_m"];
    #[inline]
    fn probe_values(&self) -> [f64; 4] {
        [self.po, self.f_pc_n, self.f_applied_n, self.x_master_m]
    }
}

impl Probes for TwoMassSlaveRow {
    const PROBES: [&'static str; 4] = ["po", "f_pc_n", "f_applied_n", "x_slave_m"];
    #[inline]
    fn probe_values(&self) -> [f64; 4] {
        [self.po, self.f_pc_n, self.f_applied_n, self.x_slave_m]
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may unwrap (workspace rule)
mod tests {
    use super::*;

    fn preset() -> Experiment {
        Experiment::embedded("two_mass_pd").unwrap()
    }

    fn fb(x: f64, v: f64) -> FeedbackIn {
        FeedbackIn {
            x_a_rad: x,
            v_a_rad_s: v,
            ..FeedbackIn::default()
        }
    }

    #[test]
    fn one_step_is_pd_on_the_received_state_then_semi_implicit_euler() {
        let e = preset();
        let p = e.two_mass_pd;
        let mut m = TwoMassMaster::new(&e, PcMode::Off);
        let h = 1e-3;
        let (row, out) = m.step(0.0, h, Some(&fb(0.02, -0.1)));
        // The state the force was computed from is what is sent.
        assert_eq!((out.x_m_rad, out.v_m_rad_s), (0.0, 0.1));
        let f = p.kp_n_m * (0.02 - 0.0) + p.kd_n_s_m * (-0.1 - 0.1);
        assert_eq!(row.f_applied_n, f);
        assert_eq!(row.f_port_n, -f);
        let v1 = 0.1 + h * (f - p.damping_n_s_m * 0.1) / p.mass_kg;
        let (row, _) = m.step(h, h, None);
        assert_eq!((row.x_master_m, row.v_master_m_s), (h * v1, v1));
        // No new sample: the last one is held.
        assert_eq!((row.x_slave_rx_m, row.v_slave_rx_m_s), (0.02, -0.1));
    }

    #[test]
    fn before_the_first_sample_the_peer_is_at_its_initial_state() {
        let e = preset();
        let mut s = TwoMassSlave::new(&e, PcMode::Off);
        let (row, out) = s.step(0.0, 1e-3, None);
        let p = e.two_mass_pd;
        assert_eq!(
            (row.x_master_rx_m, row.v_master_rx_m_s),
            (p.x0_master_m, p.v0_master_m_s)
        );
        // The master's push pulls the slave along through Kd.
        assert_eq!(row.f_applied_n, p.kd_n_s_m * p.v0_master_m_s);
        assert_eq!(out.f_s_lbf, 0.0);
        assert_eq!((out.x_a_rad, out.v_a_rad_s), (0.0, 0.0));
    }

    #[test]
    fn mirrored_sides_compute_mirrored_forces_exactly() {
        let e = preset();
        let mut m = TwoMassMaster::new(&e, PcMode::Tdpa);
        let mut s = TwoMassSlave::new(&e, PcMode::Tdpa);
        let (rm, _) = m.step(0.0, 1e-3, Some(&fb(0.3, -0.7)));
        let c = CommandIn {
            x_m_rad: 0.3,
            v_m_rad_s: -0.7,
            energy_in_j: 0.0,
        };
        let (rs, _) = s.step(0.0, 1e-3, Some(&c));
        // Master at (0, 0.1) against (0.3, -0.7); slave at (0, 0) against (0.3, -0.7):
        // the same formula, each from its own state.
        let p = e.two_mass_pd;
        assert_eq!(
            rm.f_port_n,
            p.kp_n_m * (0.0 - 0.3) + p.kd_n_s_m * (0.1 + 0.7)
        );
        assert_eq!(
            rs.f_port_n,
            p.kp_n_m * (0.0 - 0.3) + p.kd_n_s_m * (0.0 + 0.7)
        );
    }

    #[test]
    fn non_finite_samples_are_ignored_and_never_reach_the_mass() {
        let e = preset();
        let mut m = TwoMassMaster::new(&e, PcMode::Ptdpc);
        m.step(0.0, 1e-3, Some(&fb(0.01, 0.0)));
        let (row, out) = m.step(1e-3, 1e-3, Some(&fb(f64::NAN, f64::INFINITY)));
        assert_eq!((row.x_slave_rx_m, row.v_slave_rx_m_s), (0.01, 0.0));
        assert!(row.f_applied_n.is_finite() && out.x_m_rad.is_finite());
        // A huge state saturates at the actuator limit, and says so.
        let (row, _) = m.step(2e-3, 1e-3, Some(&fb(1e12, 0.0)));
        assert_eq!(row.f_applied_n, e.two_mass_pd.force_limit_n);
        assert_eq!(row.saturated, 1);
    }

    #[test]
    fn the_accumulator_pairs_rows_of_one_instant_and_measures_growth() {
        let e = preset()
            .with_overrides(&[("experiment.duration_s".into(), "4".into())])
            .unwrap();
        let mut acc = TwoMassAccumulator::new(&e);
        // Velocity difference amplitude 1 in q3 (t in [2, 3)), 2 in q4.
        for k in 0..4000 {
            let t = k as f64 * 1e-3;
            let a = if t >= 3.0 { 2.0 } else { 1.0 };
            let v = a * (t * 20.0).sin();
            acc.on_slave(
                &TwoMassSlaveRow {
                    t_s: t,
                    v_slave_m_s: -v / 2.0,
                    ..TwoMassSlaveRow::default()
                },
                1e-3,
            );
            acc.on_master(
                &TwoMassMasterRow {
                    t_s: t,
                    v_master_m_s: v / 2.0,
                    ..TwoMassMasterRow::default()
                },
                1e-3,
            );
        }
        let m = acc.finish();
        assert!((m.difference_growth - 2.0).abs() < 1e-3, "{m:?}");
        assert_eq!(m.sum_growth, 0.0);
        assert_eq!((m.master_steps, m.slave_steps), (4000, 4000));
        assert_eq!(growth(0.0, 0.0, 0.0), 0.0);
        assert_eq!(growth(0.0, 1.0, 1.0), f64::INFINITY);
        // Rounding left in a settled mode is no growth, whatever its ratio.
        assert_eq!(growth(1e-17, 3e-17, 0.1), 0.0);
        assert_eq!(growth(1e-3, 3e-3, 0.1), 3.0);
    }
}
