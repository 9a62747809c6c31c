//! Slave side: admittance causality (measured force in, velocity command out).

use crate::{EnergyLedger, PcMode, SlavePcParams, num, observer};

/// One slave-loop sample.
///
/// Sign convention: positive `f_s` resists positive motion, so `f_s·v_sc > 0`
/// is power flowing out of the channel into the vehicle steering.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SlavePcInput {
    /// Received (delayed) commanded velocity v_sc.
    pub v_sc: f64,
    /// Measured force F_s.
    pub f_s: f64,
    /// Length of this step (s); used by the energy bookkeeping only.
    pub dt_s: f64,
    /// Latest cumulative input energy of the master port, received with the
    /// samples (TDPA). The largest value heard so far is kept.
    pub remote_energy_in_j: f64,
}

/// What the slave controller did this step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SlavePcOutput {
    /// Observer value before the controller acted. Off and Ptdpc: eq. 10 power
    /// (W). Tdpa: energy observer (J), see [`EnergyLedger::observer_j`].
    pub po: f64,
    /// Raw velocity correction V_PC (eq. 12 in Ptdpc, before the gain); same
    /// sign as `f_s`.
    pub v_pc: f64,
    /// Velocity command to the steering: `v_sc − v_pc_gain·v_pc` (Ptdpc),
    /// `v_sc − v_pc` (Tdpa), `v_sc` (Off).
    pub v_cmd: f64,
    /// True when the controller engaged this step (`v_pc != 0`).
    pub active: bool,
    /// Cumulative energy the steering put into the channel (send to the master).
    pub energy_in_j: f64,
    /// Cumulative energy the controller removed, ∫ f_s·(v_sc − v_cmd) dt ≥ 0
    /// (includes the gain).
    pub dissipated_j: f64,
}

/// Slave passivity observer and controller.
///
/// - **Ptdpc**: `po = eq. 10`; if `po < 0` and `|f_s| > min_force`,
///   `v_pc = −po / f_s` (eq. 12), so `v_pc·f_s = −po`. The command becomes
///   `v_cmd = v_sc − gain·v_pc`; the minus makes the controller absorb
///   `f_s·(v_sc − v_cmd) = gain·(−po) ≥ 0`.
/// - **Tdpa**: `po = E_in,master(heard) − E_out + E_dissipated`; if `po < 0`,
///   `|f_s| > min_force` and `dt_s > 0`, `v_pc = −po / (f_s·dt_s)` and
///   `v_cmd = v_sc − v_pc`: exactly the deficit is dissipated this step. The
///   gain is not applied: it is a PTDPC tuning (paper §V-D), and scaling the
///   correction would break the exact energy balance that defines TDPA.
/// - **Off**: reports eq. 10, never acts.
///
/// Non-finite inputs and saturation behave as for [`crate::MasterPc`]. A NaN or
/// negative gain is taken as 0 (the controller must never inject energy).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SlavePc {
    mode: PcMode,
    params: SlavePcParams,
    b: Option<f64>,
    min_force: f64,
    gain: f64,
    ledger: EnergyLedger,
    remote_in_j: f64,
}

impl SlavePc {
    pub fn new(mode: PcMode, p: SlavePcParams) -> Self {
        Self {
            mode,
            params: p,
            b: num::impedance(p.b),
            min_force: num::guard(p.min_force),
            gain: num::gain(p.v_pc_gain),
            ledger: EnergyLedger::default(),
            remote_in_j: 0.0,
        }
    }

    pub fn step(&mut self, i: &SlavePcInput) -> SlavePcOutput {
        let mut ok = true;
        let v = num::signal(i.v_sc, &mut ok);
        let f = num::signal(i.f_s, &mut ok);
        let dt = num::dt_s(i.dt_s, &mut ok);
        match num::energy_j(i.remote_energy_in_j) {
            Some(e) => self.remote_in_j = self.remote_in_j.max(e),
            None => ok = false,
        }

        // f·v > 0 leaves the channel, so the power into the channel is −f·v.
        self.ledger.integrate(-f * v, dt);
        let po_w = self.b.map_or(0.0, |b| observer::slave_observer_w(f, v, b));
        let can_act = ok && f.abs() > self.min_force;

        // (po, raw v_pc, correction subtracted from v_sc)
        let (po, v_pc, dv) = match self.mode {
            PcMode::Off => (po_w, 0.0, 0.0),
            PcMode::Ptdpc => {
                if can_act && po_w < 0.0 {
                    let v_pc = num::output(-po_w / f);
                    (po_w, v_pc, num::output(self.gain * v_pc))
                } else {
                    (po_w, 0.0, 0.0)
                }
            }
            PcMode::Tdpa => {
                let po_j = self.ledger.observer_j(self.remote_in_j);
                if can_act && dt > 0.0 && po_j < 0.0 {
                    let v_pc = num::output(-po_j / f / dt);
                    (po_j, v_pc, v_pc)
                } else {
                    (po_j, 0.0, 0.0)
                }
            }
        };
        // Active means engaged: with gain 0 the Ptdpc controller still reports
        // its v_pc but changes nothing and dissipates nothing.
        let active = v_pc != 0.0;
        self.ledger.dissipate(f * dv * dt);

        SlavePcOutput {
            po,
            v_pc,
            v_cmd: v - dv,
            active,
            energy_in_j: self.ledger.in_j,
            dissipated_j: self.ledger.dissipated_j,
        }
    }

    /// Forget all energy history (start of a run).
    pub fn reset(&mut self) {
        self.ledger = EnergyLedger::default();
        self.remote_in_j = 0.0;
    }

    pub fn mode(&self) -> PcMode {
        self.mode
    }

    /// The parameters as given to [`new`](Self::new) (before sanitising).
    pub fn params(&self) -> SlavePcParams {
        self.params
    }

    /// Cumulative energies of this port.
    pub fn ledger(&self) -> EnergyLedger {
        self.ledger
    }

    /// Largest master input energy heard so far.
    pub fn remote_energy_in_j(&self) -> f64 {
        self.remote_in_j
    }

    /// TDPA observer now (after the last step's correction), in J.
    pub fn tdpa_observer_j(&self) -> f64 {
        self.ledger.observer_j(self.remote_in_j)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const P: SlavePcParams = SlavePcParams {
        b: 5.0,
        min_force: 1e-3,
        v_pc_gain: 2.0,
    };

    fn input(v_sc: f64, f_s: f64, dt_s: f64, remote: f64) -> SlavePcInput {
        SlavePcInput {
            v_sc,
            f_s,
            dt_s,
            remote_energy_in_j: remote,
        }
    }

    fn near(a: f64, e: f64) -> bool {
        (a - e).abs() <= 1e-12 * (1.0 + e.abs())
    }

    #[test]
    fn ptdpc_eq12_with_gain() {
        let mut pc = SlavePc::new(PcMode::Ptdpc, P);
        // b=5, f=2, v=1: po = 5 − 49/10 = 0.1 ≥ 0 → idle
        let o = pc.step(&input(1.0, 2.0, 0.2, 0.0));
        assert!(near(o.po, 0.1) && !o.active && o.v_cmd == 1.0, "{o:?}");
        // b=5, f=4, v=0.5: po = 1.25 − (6.5)²/10 = −2.975; v_pc = 2.975/4
        let o = pc.step(&input(0.5, 4.0, 0.2, 0.0));
        assert!(near(o.po, -2.975) && o.active, "{o:?}");
        assert!(near(o.v_pc, 2.975 / 4.0));
        assert!(near(o.v_cmd, 0.5 - 2.0 * 2.975 / 4.0));
        // absorbed power f_s·(v_sc − v_cmd) = gain·(−po)
        assert!(near(4.0 * (0.5 - o.v_cmd), 2.0 * 2.975));
        assert!(near(o.dissipated_j, 2.0 * 2.975 * 0.2));
        // f_s·v_sc > 0 both steps: energy went out of the channel only.
        assert_eq!(o.energy_in_j, 0.0);
        assert!(near(pc.ledger().out_j, (2.0 + 2.0) * 0.2));
    }

    #[test]
    fn ptdpc_guard_and_off() {
        let mut pc = SlavePc::new(PcMode::Ptdpc, P);
        // v = 0: po = −f²/(2b) < 0, but |f| at or below the guard.
        for f in [0.0, 1e-4, -1e-3] {
            let o = pc.step(&input(0.0, f, 0.2, 0.0));
            assert!(!o.active && o.v_pc == 0.0 && o.v_cmd == 0.0, "{f}: {o:?}");
        }
        let o = pc.step(&input(0.0, -2.0, 0.2, 0.0));
        assert!(o.active && near(o.po, -0.4) && near(o.v_pc, -0.2), "{o:?}");
        let mut off = SlavePc::new(PcMode::Off, P);
        let o = off.step(&input(0.5, 4.0, 0.2, 0.0));
        assert!(near(o.po, -2.975) && !o.active && o.v_cmd == 0.5 && o.v_pc == 0.0);
        assert_eq!(o.dissipated_j, 0.0);
    }

    #[test]
    fn zero_or_negative_gain_never_injects() {
        for g in [0.0, -3.0, f64::NAN] {
            let mut pc = SlavePc::new(PcMode::Ptdpc, SlavePcParams { v_pc_gain: g, ..P });
            let o = pc.step(&input(0.5, 4.0, 0.2, 0.0));
            assert!(o.active && o.v_pc > 0.0 && o.v_cmd == 0.5, "{g}: {o:?}");
            assert_eq!(o.dissipated_j, 0.0);
        }
    }

    #[test]
    fn tdpa_dissipates_exactly_the_deficit_without_gain() {
        let mut pc = SlavePc::new(PcMode::Tdpa, P);
        // f·v = 2 W out of the channel for 0.5 s, nothing heard: po = −1 J,
        // v_pc = 1 / (2·0.5) = 1, applied without the gain.
        let o = pc.step(&input(1.0, 2.0, 0.5, 0.0));
        assert!(near(o.po, -1.0) && o.active && near(o.v_pc, 1.0), "{o:?}");
        assert!(near(o.v_cmd, 0.0) && near(o.dissipated_j, 1.0));
        assert!(pc.tdpa_observer_j().abs() < 1e-12);
        // Steering pushed back into the channel: input energy for the master.
        let o = pc.step(&input(1.0, -2.0, 0.5, 4.0));
        assert!(near(o.energy_in_j, 1.0) && !o.active && near(o.po, 4.0));
    }

    #[test]
    fn non_finite_and_reset() {
        let mut pc = SlavePc::new(PcMode::Tdpa, P);
        let o = pc.step(&input(f64::NAN, 2.0, 0.5, 0.0));
        assert!(!o.active && o.v_cmd == 0.0 && o.po == 0.0, "{o:?}");
        let o = pc.step(&input(1.0, 2.0, 0.5, f64::NEG_INFINITY));
        assert!(!o.active && near(o.po, -1.0));
        pc.reset();
        assert_eq!(pc.ledger(), EnergyLedger::default());
        assert_eq!(pc.mode(), PcMode::Tdpa);
    }
}
