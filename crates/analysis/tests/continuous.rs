//! Continuous-time critical delays against independent computations.

mod common;

use std::f64::consts::{PI, TAU};

use analysis::{
    AnalysisError, Complex, Mode, PdParams, Poly, QuasiPolynomial, critical_delay, modes,
    system_critical_delay,
};
use common::{DELAY_INDEPENDENT, SETS, params};

fn crossing(p: &PdParams, mode: Mode) -> analysis::Crossing {
    critical_delay(p, mode)
        .expect("analysis succeeds")
        .expect("finite critical delay")
}

#[test]
fn characteristic_function_vanishes_at_the_crossing() {
    for p in &SETS {
        for mode in Mode::ALL {
            let c = crossing(p, mode);
            let qp = p.quasi_polynomial(mode).expect("valid");
            let s = Complex::new(0.0, c.crossing_rad_s);
            let r = qp.eval(s, c.critical_delay_s).norm();
            let scale = qp.p().eval_complex(s).norm();
            assert!(
                r <= 1e-12 * scale,
                "{p:?} {mode}: |chi| = {r:e} (scale {scale})"
            );
            // The mirror angle arg(-P/Q) is not a root (sanity of the angle order).
            let mirror = (TAU - c.critical_delay_s * c.crossing_rad_s) / c.crossing_rad_s;
            assert!(qp.eval(s, mirror).norm() > 1e-3 * scale, "{p:?} {mode}");
            // Just above T* the crossing pair moves right.
            assert!(qp.re_ds_dt(c.crossing_rad_s, c.critical_delay_s) > 0.0);
        }
    }
}

#[test]
fn crossing_matches_closed_forms() {
    for p in &SETS {
        let (m, b, kp, kd) = (p.mass_kg, p.damping_n_s_m, p.kp_n_m, p.kd_n_s_m);
        let w = ((2.0 * m * kp - b * b - 2.0 * b * kd) / (m * m)).sqrt();
        let d = crossing(p, Mode::Difference);
        let s = crossing(p, Mode::Sum);
        assert!((d.crossing_rad_s - w).abs() <= 1e-12 * w, "{p:?}");
        assert!((s.crossing_rad_s - w).abs() <= 1e-12 * w, "{p:?}");
        assert_eq!(
            p.crossing_rad_s_closed_form()
                .map(|x| (x - w).abs() < 1e-12),
            Some(true)
        );
        let theta =
            (w * (m * kd * w * w + b * kp)).atan2(m * kp * w * w - kp * kp - kd * (b + kd) * w * w);
        assert!(theta > 0.0 && theta < PI);
        assert!((d.critical_delay_s - theta / w).abs() <= 1e-12, "{p:?}");
        assert!(
            (s.critical_delay_s - (theta + PI) / w).abs() <= 1e-12,
            "{p:?}"
        );
        let (mode, sys) = system_critical_delay(p).expect("ok").expect("finite");
        assert_eq!(mode, Mode::Difference);
        assert_eq!(sys, d);
    }
}

#[test]
fn reference_values() {
    // Pinned from this implementation and the closed forms above.
    let want = [
        (0.205_774, 0.717_092, 6.144_10),
        (0.060_168, 0.289_292, 13.711_31),
        (0.651_533, 1.657_777, 3.122_10),
        (0.020_271, 0.244_670, 14.0),
    ];
    for (p, (td, ts, w)) in SETS.iter().zip(want) {
        let d = crossing(p, Mode::Difference);
        let s = crossing(p, Mode::Sum);
        assert!((d.critical_delay_s - td).abs() < 1e-6, "{p:?} {d:?}");
        assert!((s.critical_delay_s - ts).abs() < 1e-6, "{p:?} {s:?}");
        assert!((d.crossing_rad_s - w).abs() < 1e-5, "{p:?} {d:?}");
    }
}

#[test]
fn delay_independent_stability_boundary() {
    for (mode, c) in modes(&DELAY_INDEPENDENT).expect("ok") {
        assert!(c.is_none(), "{mode}: {c:?}");
    }
    assert_eq!(DELAY_INDEPENDENT.crossing_rad_s_closed_form(), None);
    // b (b + 2 Kd) >= 2 m Kp with m = 1, b = 0.5, Kp = 20: Kd >= 39.75.
    assert!(
        critical_delay(&params(1.0, 0.5, 20.0, 39.8), Mode::Difference)
            .expect("ok")
            .is_none()
    );
    assert!(
        critical_delay(&params(1.0, 0.5, 20.0, 39.7), Mode::Difference)
            .expect("ok")
            .is_some()
    );
    // Without damping to ground no Kd makes it delay-independent.
    assert!(
        critical_delay(&params(1.0, 0.0, 20.0, 1e4), Mode::Difference)
            .expect("ok")
            .is_some()
    );
    // No position coupling: |Q| = Kd w < |P| everywhere.
    let free = params(1.0, 0.5, 0.0, 2.0);
    for (_, c) in modes(&free).expect("ok") {
        assert!(c.is_none());
    }
}

#[test]
fn names_and_order_of_modes() {
    let v = modes(&SETS[0]).expect("ok");
    let names: Vec<&str> = v.iter().map(|(m, _)| m.name()).collect();
    assert_eq!(names, ["difference", "sum"]);
    assert_eq!(Mode::Sum.to_string(), "sum");
}

#[test]
fn invalid_inputs_are_rejected_by_name() {
    let bad = [
        (params(0.0, 1.0, 1.0, 1.0), "mass_kg"),
        (params(-1.0, 1.0, 1.0, 1.0), "mass_kg"),
        (params(f64::NAN, 1.0, 1.0, 1.0), "mass_kg"),
        (params(1.0, -0.1, 1.0, 1.0), "damping_n_s_m"),
        (params(1.0, 1.0, f64::INFINITY, 1.0), "kp_n_m"),
        (params(1.0, 1.0, 1.0, -2.0), "kd_n_s_m"),
    ];
    for (p, field) in bad {
        match critical_delay(&p, Mode::Difference) {
            Err(AnalysisError::InvalidParameter { name, .. }) => assert_eq!(name, field),
            other => panic!("{p:?}: {other:?}"),
        }
    }
}

#[test]
fn undamped_and_degenerate_cases() {
    // b = Kd = 0: the difference mode is marginal (m s^2 + 2 Kp) at T = 0.
    assert!(matches!(
        critical_delay(&params(1.0, 0.0, 10.0, 0.0), Mode::Difference),
        Err(AnalysisError::UnstableAtZeroDelay(_))
    ));
    // b = 0 sum mode: double root at 0 for T = 0 only; the second one moves
    // left for T > 0, so the mode is stable until its crossing.
    let p = params(1.0, 0.0, 10.0, 1.0);
    let c = crossing(&p, Mode::Sum);
    let qp = p.quasi_polynomial(Mode::Sum).expect("valid");
    assert!(
        qp.eval(Complex::new(0.0, c.crossing_rad_s), c.critical_delay_s)
            .norm()
            < 1e-10
    );
    // b = Kp = 0: free undamped sum mode, two zero roots for every T.
    assert!(matches!(
        critical_delay(&params(1.0, 0.0, 0.0, 1.0), Mode::Sum),
        Err(AnalysisError::Degenerate(_))
    ));
}

#[test]
fn hayes_scalar_equation() {
    // s + a + k e^{-sT}: stable for all T iff k <= a; else
    // T* = acos(-a/k) / sqrt(k^2 - a^2)  (Hayes 1950).
    for (a, k) in [(1.0, 2.0), (0.5, 3.0), (2.0, 2.5)] {
        let qp =
            QuasiPolynomial::new(Poly::new(vec![a, 1.0]), Poly::new(vec![k])).expect("retarded");
        let c = qp.first_instability().expect("ok").expect("finite");
        let w: f64 = (k * k - a * a).sqrt();
        assert!((c.crossing_rad_s - w).abs() < 1e-12 * w);
        assert!(
            (c.critical_delay_s - (-a / k).acos() / w).abs() < 1e-12,
            "{a} {k}"
        );
    }
    let qp =
        QuasiPolynomial::new(Poly::new(vec![2.0, 1.0]), Poly::new(vec![1.5])).expect("retarded");
    assert_eq!(qp.first_instability().expect("ok"), None);
    // k < -a (negative feedback the other way): unstable at T = 0.
    let qp =
        QuasiPolynomial::new(Poly::new(vec![1.0, 1.0]), Poly::new(vec![-2.0])).expect("retarded");
    assert!(matches!(
        qp.first_instability(),
        Err(AnalysisError::UnstableAtZeroDelay(_))
    ));
}

#[test]
fn general_degree_and_stability_switches() {
    // (s+1)^3 + k e^{-sT}: G(u) = (1+u)^3 - k^2, cubic, goes through Aberth.
    let k = 4.0; // Routh: 3 * 3 > 1 + k, stable at T = 0
    let p = Poly::from_real_roots(&[-1.0, -1.0, -1.0]);
    let qp = QuasiPolynomial::new(p, Poly::new(vec![k])).expect("retarded");
    let c = qp.first_instability().expect("ok").expect("finite");
    let w = (k.powf(2.0 / 3.0) - 1.0_f64).sqrt();
    assert!((c.crossing_rad_s - w).abs() < 1e-10);
    assert!(qp.eval(Complex::new(0.0, w), c.critical_delay_s).norm() < 1e-10);
    // Phase: e^{jwT} = -k/(1+jw)^3  =>  wT = pi - 3 atan(w) (mod 2 pi).
    let want = (PI - 3.0 * w.atan()).rem_euclid(TAU) / w;
    assert!((c.critical_delay_s - want).abs() < 1e-12);

    // s^2 + 0.1 s + 1 + 0.5 e^{-sT}: two crossing frequencies; the higher one
    // destabilises, the lower one stabilises (stability switches).
    let qp = QuasiPolynomial::new(Poly::new(vec![1.0, 0.1, 1.0]), Poly::new(vec![0.5]))
        .expect("retarded");
    let ws = qp.crossing_frequencies().expect("ok");
    assert_eq!(ws.len(), 2);
    let disc: f64 = 1.99_f64 * 1.99 - 3.0;
    let (ulo, uhi) = ((1.99 - disc.sqrt()) / 2.0, (1.99 + disc.sqrt()) / 2.0);
    assert!((ws[0] - ulo.sqrt()).abs() < 1e-12 && (ws[1] - uhi.sqrt()).abs() < 1e-12);
    let ev = qp.crossing_events().expect("ok");
    assert!(ev[0].re_ds_dt < 0.0 && ev[1].re_ds_dt > 0.0);
    let c = qp.first_instability().expect("ok").expect("finite");
    assert_eq!(c.crossing_rad_s, ws[1]);
    assert!(ev[1].delay_s < ev[0].delay_s);
    // Independent check: G sign scan on a fine grid finds the same two roots.
    let g = qp.crossing_polynomial();
    let mut changes = 0;
    let mut prev = g.eval(1e-6);
    for i in 1..=20_000 {
        let u = 1e-6 + 3.0 * f64::from(i) / 20_000.0;
        let v = g.eval(u);
        if (v > 0.0) != (prev > 0.0) {
            changes += 1;
        }
        prev = v;
    }
    assert_eq!(changes, 2);
}

#[test]
fn neutral_and_bad_quasi_polynomials_are_rejected() {
    assert!(matches!(
        QuasiPolynomial::new(Poly::new(vec![1.0, 1.0]), Poly::new(vec![0.0, 0.5])),
        Err(AnalysisError::NotRetarded { .. })
    ));
    assert!(matches!(
        QuasiPolynomial::new(Poly::new(vec![1.0, f64::NAN]), Poly::new(vec![1.0])),
        Err(AnalysisError::NonFiniteCoefficient { index: 1, .. })
    ));
}
