//! Master side: impedance causality (local velocity in, feedback force out).

use crate::{EnergyLedger, MasterPcParams, PcMode, num, observer};

/// One master-loop sample.
///
/// Sign convention: positive `f_mc` resists positive `v_m`, so `f_mc·v_m > 0`
/// is power flowing from the wheel into the channel.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MasterPcInput {
    /// Local wheel velocity.
    pub v_m: f64,
    /// Received (delayed) feedback force F_mc.
    pub f_mc: f64,
    /// Length of this step (s); used by the energy bookkeeping only.
    pub dt_s: f64,
    /// Latest cumulative input energy of the slave port, received with the
    /// samples (TDPA). Out-of-order samples are harmless: the largest value
    /// heard so far is kept, since the slave's total only grows.
    pub remote_energy_in_j: f64,
}

/// What the master controller did this step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MasterPcOutput {
    /// Observer value before the controller acted. Off and Ptdpc: eq. 9 power
    /// (W). Tdpa: energy observer (J), see [`EnergyLedger::observer_j`].
    pub po: f64,
    /// Force correction F_PC (eq. 11 in Ptdpc); same sign as `v_m`, so it
    /// always opposes the motion.
    pub f_pc: f64,
    /// Force to render on the wheel: `f_mc + f_pc`.
    pub f_fb: f64,
    /// True when the controller applied a correction this step.
    pub active: bool,
    /// Cumulative energy the wheel put into the channel (send to the slave).
    pub energy_in_j: f64,
    /// Cumulative energy the controller removed, ∫ f_pc·v_m dt ≥ 0.
    pub dissipated_j: f64,
}

/// Master passivity observer and controller.
///
/// - **Ptdpc**: `po = eq. 9`; if `po < 0` and `|v_m| > min_velocity`,
///   `f_pc = −po / v_m`, so the controller power `f_pc·v_m = −po` cancels the
///   observed power exactly and acts like a damper `α·v_m`, `α = −po/v_m² ≥ 0`
///   (eq. 5, 11).
/// - **Tdpa**: `po = E_in,slave(heard) − E_out + E_dissipated`; if `po < 0`,
///   `|v_m| > min_velocity` and `dt_s > 0`, `f_pc = −po / (v_m·dt_s)`, which
///   dissipates exactly the deficit this step, bringing the observer back to 0.
/// - **Off**: reports eq. 9, never acts.
///
/// A step with any non-finite input treats that input as 0 and does not act.
/// Corrections saturate at ±1e150 (only reachable with absurd inputs, e.g.
/// `min_velocity = 0` and `|v_m|` ~ 1e-100); then the cancellation is partial
/// and `dissipated_j` records what was actually removed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MasterPc {
    mode: PcMode,
    params: MasterPcParams,
    /// Sanitised `b`; `None` disables the power observer (po reported 0).
    b: Option<f64>,
    min_velocity: f64,
    ledger: EnergyLedger,
    remote_in_j: f64,
}

impl MasterPc {
    pub fn new(mode: PcMode, p: MasterPcParams) -> Self {
        Self {
            mode,
            params: p,
            b: num::impedance(p.b),
            min_velocity: num::guard(p.min_velocity),
            ledger: EnergyLedger::default(),
            remote_in_j: 0.0,
        }
    }

    #[inline]
    pub fn step(&mut self, i: &MasterPcInput) -> MasterPcOutput {
        let mut ok = true;
        let v = num::signal(i.v_m, &mut ok);
        let f = num::signal(i.f_mc, &mut ok);
        let dt = num::dt_s(i.dt_s, &mut ok);
        match num::energy_j(i.remote_energy_in_j) {
            Some(e) => self.remote_in_j = self.remote_in_j.max(e),
            None => ok = false,
        }

        self.ledger.integrate(f * v, dt);
        let po_w = self.b.map_or(0.0, |b| observer::master_observer_w(f, v, b));
        let can_act = ok && v.abs() > self.min_velocity;

        let (po, f_pc) = match self.mode {
            PcMode::Off => (po_w, 0.0),
            PcMode::Ptdpc => {
                let f_pc = if can_act && po_w < 0.0 {
                    num::output(-po_w / v)
                } else {
                    0.0
                };
                (po_w, f_pc)
            }
            PcMode::Tdpa => {
                let po_j = self.ledger.observer_j(self.remote_in_j);
                let f_pc = if can_act && dt > 0.0 && po_j < 0.0 {
                    num::output(-po_j / v / dt)
                } else {
                    0.0
                };
                (po_j, f_pc)
            }
        };
        let active = f_pc != 0.0;
        if active {
            self.ledger.dissipate(f_pc * v * dt);
        }

        MasterPcOutput {
            po,
            f_pc,
            f_fb: f + f_pc,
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
    pub fn params(&self) -> MasterPcParams {
        self.params
    }

    /// Cumulative energies of this port.
    pub fn ledger(&self) -> EnergyLedger {
        self.ledger
    }

    /// Largest slave input energy heard so far.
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

    const P: MasterPcParams = MasterPcParams {
        b: 80.0,
        min_velocity: 1e-3,
    };

    fn input(v_m: f64, f_mc: f64, dt_s: f64, remote: f64) -> MasterPcInput {
        MasterPcInput {
            v_m,
            f_mc,
            dt_s,
            remote_energy_in_j: remote,
        }
    }

    fn near(a: f64, e: f64) -> bool {
        (a - e).abs() <= 1e-12 * (1.0 + e.abs())
    }

    #[test]
    fn ptdpc_cancels_active_power_eq11() {
        let mut pc = MasterPc::new(PcMode::Ptdpc, P);
        // po = 100/160 − 5 − 80·0.25/2 = −14.375; f_pc = 14.375/0.5 = 28.75
        let o = pc.step(&input(0.5, -10.0, 0.01, 0.0));
        assert!(near(o.po, -14.375), "{o:?}");
        assert!(near(o.f_pc, 28.75), "{o:?}");
        assert!(near(o.f_fb, 18.75), "{o:?}");
        assert!(o.active);
        assert!(near(o.dissipated_j, 28.75 * 0.5 * 0.01));
        // The wheel was pulled along (power out of the channel): no input energy.
        assert_eq!(o.energy_in_j, 0.0);
        assert!(near(pc.ledger().out_j, 10.0 * 0.5 * 0.01));
    }

    #[test]
    fn ptdpc_idle_when_passive() {
        let mut pc = MasterPc::new(PcMode::Ptdpc, P);
        // f = b v: po = b v² = 0.8 ≥ 0
        let o = pc.step(&input(0.1, 8.0, 0.01, 0.0));
        assert!(near(o.po, 0.8));
        assert!(!o.active);
        assert_eq!((o.f_pc, o.f_fb, o.dissipated_j), (0.0, 8.0, 0.0));
        assert!(near(o.energy_in_j, 0.8 * 0.01));
    }

    #[test]
    fn ptdpc_guard_disables_near_zero_velocity() {
        let mut pc = MasterPc::new(PcMode::Ptdpc, P);
        for v in [0.0, 1e-4, -1e-3] {
            let o = pc.step(&input(v, -10.0, 0.01, 0.0));
            assert!(!o.active && o.f_pc == 0.0 && o.f_fb == -10.0, "{v}: {o:?}");
        }
        // A negative velocity just above the guard engages, pushing back:
        // f = 0 gives po = −b v²/2 and f_pc = b v / 2 = −0.08.
        let o = pc.step(&input(-2e-3, 0.0, 0.01, 0.0));
        assert!(o.active && near(o.f_pc, -0.08), "{o:?}");
    }

    #[test]
    fn off_observes_but_never_acts() {
        let mut pc = MasterPc::new(PcMode::Off, P);
        let o = pc.step(&input(0.5, -10.0, 0.01, 0.0));
        assert!(near(o.po, -14.375));
        assert!(!o.active);
        assert_eq!((o.f_pc, o.f_fb, o.dissipated_j), (0.0, -10.0, 0.0));
    }

    #[test]
    fn tdpa_dissipates_exactly_the_deficit() {
        let mut pc = MasterPc::new(PcMode::Tdpa, P);
        // P = −2 W for 0.5 s: 1 J released, nothing heard: po = −1 J,
        // f_pc = 1 / (1·0.5) = 2 N.
        let o = pc.step(&input(1.0, -2.0, 0.5, 0.0));
        assert!(near(o.po, -1.0) && o.active && near(o.f_pc, 2.0), "{o:?}");
        assert!(near(o.f_fb, 0.0) && near(o.dissipated_j, 1.0));
        assert!(pc.tdpa_observer_j().abs() < 1e-12);
        // Slave input of 3 J heard: 3 − 2 + 1 = 2 J in reserve, no action.
        let o = pc.step(&input(1.0, -2.0, 0.5, 3.0));
        assert!(near(o.po, 2.0) && !o.active && o.f_fb == -2.0, "{o:?}");
        // Wheel pushing into the channel fills energy_in_j.
        let o = pc.step(&input(1.0, 4.0, 0.25, 3.0));
        assert!(near(o.energy_in_j, 1.0) && !o.active);
    }

    #[test]
    fn tdpa_guard_defers_the_deficit() {
        let mut pc = MasterPc::new(PcMode::Tdpa, P);
        // Released 1 J while too slow to act... (v below guard, P = −f·v tiny)
        let o = pc.step(&input(5e-4, -4000.0, 0.5, 0.0));
        assert!(near(o.po, -1.0) && !o.active, "{o:?}");
        // ...and a zero-length step cannot act either.
        let o = pc.step(&input(1.0, 0.0, 0.0, 0.0));
        assert!(near(o.po, -1.0) && !o.active, "{o:?}");
        // The next regular step removes the accumulated 1 J.
        let o = pc.step(&input(-1.0, 0.0, 0.1, 0.0));
        assert!(
            o.active && near(o.f_pc, -10.0) && near(o.dissipated_j, 1.0),
            "{o:?}"
        );
        assert!(pc.tdpa_observer_j().abs() < 1e-12);
    }

    #[test]
    fn remote_energy_keeps_the_largest_heard() {
        let mut pc = MasterPc::new(PcMode::Tdpa, P);
        pc.step(&input(0.0, 0.0, 0.1, 5.0));
        pc.step(&input(0.0, 0.0, 0.1, 2.0)); // stale, out of order
        assert_eq!(pc.remote_energy_in_j(), 5.0);
        pc.step(&input(0.0, 0.0, 0.1, f64::NAN));
        assert_eq!(pc.remote_energy_in_j(), 5.0);
        pc.reset();
        assert_eq!(pc.remote_energy_in_j(), 0.0);
        assert_eq!(pc.ledger(), EnergyLedger::default());
    }

    #[test]
    fn non_finite_input_is_zero_and_does_not_act() {
        let mut pc = MasterPc::new(PcMode::Ptdpc, P);
        // f_mc NaN → 0: po = −b v²/2 = −10 would call for action, but not now.
        let o = pc.step(&input(0.5, f64::NAN, 0.01, 0.0));
        assert!(near(o.po, -10.0) && !o.active && o.f_fb == 0.0, "{o:?}");
        let o = pc.step(&input(0.5, -10.0, 0.01, f64::INFINITY));
        assert!(!o.active && o.f_fb == -10.0);
        let o = pc.step(&input(0.5, -10.0, f64::NAN, 0.0));
        assert!(!o.active && o.f_fb == -10.0);
    }

    #[test]
    fn invalid_b_disables_the_power_observer_only() {
        let bad = MasterPcParams { b: 0.0, ..P };
        let o = MasterPc::new(PcMode::Ptdpc, bad).step(&input(0.5, -10.0, 0.01, 0.0));
        assert!(o.po == 0.0 && !o.active);
        let o = MasterPc::new(PcMode::Tdpa, bad).step(&input(1.0, -2.0, 0.5, 0.0));
        assert!(o.active && near(o.f_pc, 2.0));
    }
}
