//! Property tests of the controllers' invariants (both sides, all modes).

use crate::*;
use proptest::num::f64 as pf;
use proptest::prelude::*;

/// Any finite f64, extremes (1e±300, subnormals, 0) included.
fn finite() -> impl Strategy<Value = f64> {
    pf::NORMAL | pf::SUBNORMAL | pf::ZERO
}

/// Physically plausible magnitudes, either sign.
fn moderate() -> impl Strategy<Value = f64> {
    prop_oneof![-1e6f64..1e6, -1.0f64..1.0, Just(0.0)]
}

fn mode() -> impl Strategy<Value = PcMode> {
    prop::sample::select(PcMode::ALL.to_vec())
}

fn master_params() -> impl Strategy<Value = MasterPcParams> {
    (1e-3f64..1e3, 0.0f64..1e-2).prop_map(|(b, min_velocity)| MasterPcParams { b, min_velocity })
}

fn slave_params() -> impl Strategy<Value = SlavePcParams> {
    (1e-3f64..1e3, 0.0f64..1e-2, 0.0f64..5.0).prop_map(|(b, min_force, v_pc_gain)| SlavePcParams {
        b,
        min_force,
        v_pc_gain,
    })
}

fn minput(v_m: f64, f_mc: f64, dt_s: f64, remote: f64) -> MasterPcInput {
    MasterPcInput {
        v_m,
        f_mc,
        dt_s,
        remote_energy_in_j: remote,
    }
}

fn sinput(v_sc: f64, f_s: f64, dt_s: f64, remote: f64) -> SlavePcInput {
    SlavePcInput {
        v_sc,
        f_s,
        dt_s,
        remote_energy_in_j: remote,
    }
}

fn master_finite(o: &MasterPcOutput) -> bool {
    [o.po, o.f_pc, o.f_fb, o.energy_in_j, o.dissipated_j]
        .iter()
        .all(|x| x.is_finite())
}

fn slave_finite(o: &SlavePcOutput) -> bool {
    [o.po, o.v_pc, o.v_cmd, o.energy_in_j, o.dissipated_j]
        .iter()
        .all(|x| x.is_finite())
}

/// Tolerance for an energy balance whose terms have magnitude `scale`.
fn tol(scale: f64) -> f64 {
    1e-9 * scale + 1e-300
}

proptest! {
    #[test]
    fn ptdpc_master_cancels_observed_power(
        p in master_params(), v in moderate(), f in moderate(), dt in 0.0f64..1.0,
    ) {
        let mut pc = MasterPc::new(PcMode::Ptdpc, p);
        let o = pc.step(&minput(v, f, dt, 0.0));
        let p_ctr = o.f_pc * v;
        let should_act = o.po < 0.0 && v.abs() > p.min_velocity;
        prop_assert_eq!(o.active, should_act, "{:?}", o);
        if o.active {
            prop_assert!((o.po + p_ctr).abs() <= tol(o.po.abs()), "{:?}", o);
            prop_assert!(p_ctr >= 0.0);
            prop_assert!((o.dissipated_j - p_ctr * dt).abs() <= tol(p_ctr * dt));
        } else {
            prop_assert_eq!((o.f_pc, o.f_fb, o.dissipated_j), (0.0, f, 0.0));
        }
        prop_assert_eq!(o.f_fb, f + o.f_pc);
    }

    #[test]
    fn ptdpc_slave_cancels_observed_power(
        p in slave_params(), v in moderate(), f in moderate(), dt in 0.0f64..1.0,
    ) {
        let mut pc = SlavePc::new(PcMode::Ptdpc, p);
        let o = pc.step(&sinput(v, f, dt, 0.0));
        let should_act = o.po < 0.0 && f.abs() > p.min_force;
        prop_assert_eq!(o.active, should_act, "{:?}", o);
        if o.active {
            // eq. 12 cancels exactly; the applied (gained) correction absorbs gain·(−po).
            prop_assert!((o.po + o.v_pc * f).abs() <= tol(o.po.abs()), "{:?}", o);
            let absorbed_w = f * (v - o.v_cmd);
            prop_assert!(absorbed_w >= 0.0);
            prop_assert!((absorbed_w + p.v_pc_gain * o.po).abs()
                <= tol(p.v_pc_gain * o.po.abs() + (f * v).abs()), "{:?}", o);
        } else {
            prop_assert_eq!((o.v_pc, o.v_cmd, o.dissipated_j), (0.0, v, 0.0));
        }
    }

    #[test]
    fn off_never_acts(
        pm in master_params(), ps in slave_params(),
        steps in prop::collection::vec((moderate(), moderate(), 0.0f64..1.0, 0.0f64..10.0), 1..20),
    ) {
        let mut m = MasterPc::new(PcMode::Off, pm);
        let mut s = SlavePc::new(PcMode::Off, ps);
        for (v, f, dt, e) in steps {
            let om = m.step(&minput(v, f, dt, e));
            prop_assert!(!om.active && om.f_pc == 0.0 && om.f_fb == f && om.dissipated_j == 0.0);
            prop_assert_eq!(om.po, master_observer_w(f, v, pm.b));
            let os = s.step(&sinput(v, f, dt, e));
            prop_assert!(!os.active && os.v_pc == 0.0 && os.v_cmd == v && os.dissipated_j == 0.0);
            prop_assert_eq!(os.po, slave_observer_w(f, v, ps.b));
        }
    }

    #[test]
    fn nothing_acts_at_zero_velocity_or_force(
        m in mode(), pm in master_params(), ps in slave_params(),
        x in finite(), dt in finite(), e in finite(),
    ) {
        let o = MasterPc::new(m, pm).step(&minput(0.0, x, dt, e));
        prop_assert!(!o.active && o.f_pc == 0.0, "{:?}", o);
        let o = SlavePc::new(m, ps).step(&sinput(x, 0.0, dt, e));
        prop_assert!(!o.active && o.v_pc == 0.0 && o.v_cmd == x.clamp(-1e100, 1e100), "{:?}", o);
    }

    #[test]
    fn nothing_acts_below_the_guards(
        m in mode(), v in -1.0f64..1.0, f in -1.0f64..1.0, dt in 0.0f64..1.0,
    ) {
        // Guards above every |signal|.
        let pm = MasterPcParams { b: 80.0, min_velocity: 1.0 };
        let ps = SlavePcParams { b: 5.0, min_force: 1.0, v_pc_gain: 2.0 };
        prop_assert!(!MasterPc::new(m, pm).step(&minput(v, f, dt, 0.0)).active);
        prop_assert!(!SlavePc::new(m, ps).step(&sinput(v, f, dt, 0.0)).active);
    }

    #[test]
    fn outputs_stay_finite_for_any_finite_input(
        m in mode(),
        b in finite(), guard in finite(), gain in finite(),
        steps in prop::collection::vec((finite(), finite(), finite(), finite()), 1..12),
    ) {
        let mut mpc = MasterPc::new(m, MasterPcParams { b, min_velocity: guard });
        let mut spc = SlavePc::new(m, SlavePcParams { b, min_force: guard, v_pc_gain: gain });
        let (mut dm, mut ds) = (0.0, 0.0);
        for (v, f, dt, e) in steps {
            let o = mpc.step(&minput(v, f, dt, e));
            prop_assert!(master_finite(&o), "{:?}", o);
            prop_assert!(o.dissipated_j >= dm);
            prop_assert!(mpc.tdpa_observer_j().is_finite());
            dm = o.dissipated_j;
            let o = spc.step(&sinput(v, f, dt, e));
            prop_assert!(slave_finite(&o), "{:?}", o);
            prop_assert!(o.dissipated_j >= ds);
            prop_assert!(spc.tdpa_observer_j().is_finite());
            ds = o.dissipated_j;
        }
    }

    #[test]
    fn extreme_magnitudes_stay_finite(
        m in mode(),
        v in prop::sample::select(vec![1e150, -1e150, 1e-150, f64::MAX, -f64::MIN_POSITIVE, 1.0]),
        f in prop::sample::select(vec![1e150, -1e150, 1e-150, f64::MIN, f64::MIN_POSITIVE, -1.0]),
        dt in prop::sample::select(vec![1e150, 1e-150, 1e-3, f64::MAX]),
        e in prop::sample::select(vec![0.0, 1e150, f64::MAX]),
    ) {
        let mut mpc = MasterPc::new(m, MasterPcParams { b: 80.0, min_velocity: 0.0 });
        let mut spc = SlavePc::new(m, SlavePcParams { b: 5.0, min_force: 0.0, v_pc_gain: 2.0 });
        for _ in 0..3 {
            let o = mpc.step(&minput(v, f, dt, e));
            prop_assert!(master_finite(&o), "{:?}", o);
            let o = spc.step(&sinput(v, f, dt, e));
            prop_assert!(slave_finite(&o), "{:?}", o);
        }
    }

    #[test]
    fn non_finite_input_never_acts(
        m in mode(), pm in master_params(), ps in slave_params(),
        vals in (moderate(), moderate(), 0.0f64..1.0, 0.0f64..10.0),
        which in 0usize..4,
        bad in prop::sample::select(vec![f64::NAN, f64::INFINITY, f64::NEG_INFINITY]),
    ) {
        let mut a = [vals.0, vals.1, vals.2, vals.3];
        a[which] = bad;
        let o = MasterPc::new(m, pm).step(&minput(a[0], a[1], a[2], a[3]));
        prop_assert!(!o.active && o.f_pc == 0.0 && master_finite(&o), "{:?}", o);
        let o = SlavePc::new(m, ps).step(&sinput(a[0], a[1], a[2], a[3]));
        prop_assert!(!o.active && o.v_pc == 0.0 && slave_finite(&o), "{:?}", o);
    }

    #[test]
    fn tdpa_master_restores_the_observer(
        p in master_params(),
        steps in prop::collection::vec((moderate(), moderate(), 0.0f64..0.1, 0.0f64..100.0), 1..40),
    ) {
        let mut pc = MasterPc::new(PcMode::Tdpa, p);
        let (mut remote, mut diss) = (0.0, 0.0);
        for (v, f, dt, de) in steps {
            remote += de;
            let before = pc.ledger();
            let o = pc.step(&minput(v, f, dt, remote));
            let l = pc.ledger();
            let scale = remote + l.out_j + l.dissipated_j;
            // Reported po is the observer after integrating this step, before acting.
            prop_assert!((o.po - (remote - l.out_j + before.dissipated_j)).abs() <= tol(scale));
            if o.active {
                prop_assert!(o.po < 0.0 && o.f_pc * v >= 0.0);
                prop_assert!(pc.tdpa_observer_j() >= -tol(scale), "{:?} {:?}", o, l);
            } else {
                prop_assert!(o.po >= 0.0 || v.abs() <= p.min_velocity || dt == 0.0, "{:?}", o);
            }
            prop_assert!(o.dissipated_j >= diss);
            diss = o.dissipated_j;
        }
    }

    #[test]
    fn tdpa_slave_restores_the_observer(
        p in slave_params(),
        steps in prop::collection::vec((moderate(), moderate(), 0.0f64..0.1, 0.0f64..100.0), 1..40),
    ) {
        let mut pc = SlavePc::new(PcMode::Tdpa, p);
        let (mut remote, mut diss) = (0.0, 0.0);
        for (v, f, dt, de) in steps {
            remote += de;
            let o = pc.step(&sinput(v, f, dt, remote));
            let l = pc.ledger();
            let scale = remote + l.out_j + l.dissipated_j;
            if o.active {
                prop_assert!(o.po < 0.0 && f * (v - o.v_cmd) >= 0.0);
                prop_assert!(pc.tdpa_observer_j() >= -tol(scale), "{:?} {:?}", o, l);
            } else {
                prop_assert!(o.po >= 0.0 || f.abs() <= p.min_force || dt == 0.0, "{:?}", o);
            }
            prop_assert!(o.dissipated_j >= diss);
            diss = o.dissipated_j;
        }
    }
}
