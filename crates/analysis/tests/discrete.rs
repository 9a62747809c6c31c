//! Sampled-loop critical delays: the characteristic polynomial against a
//! direct simulation of the two-mass sampled loop, the crossing theory
//! against a brute-force scan, and the discretisation bound.

mod common;

use analysis::poly::is_schur;
use analysis::{
    AnalysisError, Complex, Mode, PdParams, Poly, SPECTRAL_TOLERANCE, characteristic_polynomial,
    critical_delay, discrete_critical_delay, discrete_critical_delay_scan,
    discrete_crossing_prediction, discretisation_bound_s, discretisation_coefficient,
    reduced_characteristic_polynomial, spectral_radius,
};
use common::{DELAY_INDEPENDENT, SETS};

/// Rows `[x_m, v_m, x_s, v_s]` of the sampled loop of the brief, run
/// independently of the analysis code: each side computes
/// `F = Kp (x_r[k-N] - x) + Kd (v_r[k-N] - v)` (zero history before k = 0),
/// then `v += h (F - b v)/m; x += h v`.
fn simulate(p: &PdParams, h: f64, n: usize, steps: usize, start: [f64; 4]) -> Vec<[f64; 4]> {
    let (m, b, kp, kd) = (p.mass_kg, p.damping_n_s_m, p.kp_n_m, p.kd_n_s_m);
    let mut rows = Vec::with_capacity(steps + 1);
    rows.push(start);
    for k in 0..steps {
        let [xm, vm, xs, vs] = rows[k];
        let [dxm, dvm, dxs, dvs] = if k >= n { rows[k - n] } else { [0.0; 4] };
        let fm = kp * (dxs - xm) + kd * (dvs - vm);
        let fs = kp * (dxm - xs) + kd * (dvm - vs);
        let vm1 = vm + h * (fm - b * vm) / m;
        let vs1 = vs + h * (fs - b * vs) / m;
        rows.push([xm + h * vm1, vm1, xs + h * vs1, vs1]);
    }
    rows
}

fn mode_of(mode: Mode, r: &[f64; 4], velocity: bool) -> f64 {
    let (a, b) = if velocity { (r[1], r[3]) } else { (r[0], r[2]) };
    match mode {
        Mode::Difference => a - b,
        Mode::Sum => a + b,
    }
}

fn continuous(p: &PdParams, mode: Mode) -> analysis::Crossing {
    critical_delay(p, mode).expect("ok").expect("finite")
}

fn sampled(p: &PdParams, mode: Mode, h: f64) -> analysis::DiscreteCrossing {
    discrete_critical_delay(p, mode, h)
        .expect("ok")
        .expect("finite")
}

#[test]
fn characteristic_polynomial_annihilates_the_simulated_loop() {
    let h = 5e-3;
    for p in &SETS {
        for n in [0, 1, 3, 17] {
            let rows = simulate(p, h, n, 3 * n + 60, [0.01, -0.2, -0.003, 0.05]);
            for mode in Mode::ALL {
                let chi = characteristic_polynomial(p, mode, h, n).expect("valid");
                let c = chi.coeffs();
                assert_eq!(c.len(), n + 3);
                let y: Vec<f64> = rows.iter().map(|r| mode_of(mode, r, false)).collect();
                for k in 1..y.len() - c.len() {
                    let (mut r, mut scale) = (0.0, 0.0);
                    for (i, ci) in c.iter().enumerate() {
                        r += ci * y[k + i];
                        scale += (ci * y[k + i]).abs();
                    }
                    assert!(
                        r.abs() <= 1e-12 * scale,
                        "{p:?} {mode} N={n} k={k}: {r:e} / {scale:e}"
                    );
                }
            }
        }
    }
}

#[test]
fn rigid_body_root_is_divided_out_exactly() {
    let h = 2e-3;
    for p in &SETS {
        for n in [0, 1, 5, 40] {
            let full = characteristic_polynomial(p, Mode::Sum, h, n).expect("valid");
            let red = reduced_characteristic_polynomial(p, Mode::Sum, h, n).expect("valid");
            let back = red.mul(&Poly::new(vec![-1.0, 1.0]));
            assert_eq!(back.coeffs().len(), full.coeffs().len());
            for (a, b) in back.coeffs().iter().zip(full.coeffs()) {
                assert!((a - b).abs() <= 1e-14 * p.mass_kg, "{p:?} N={n}");
            }
            assert!(full.eval(1.0).abs() < 1e-15);
            assert!(
                red.eval(1.0).abs() > 1e-9,
                "{p:?} N={n}: z = 1 still a root"
            );
        }
    }
}

#[test]
fn critical_step_is_floor_nu0_plus_one_and_matches_brute_force() {
    for p in &SETS {
        for mode in Mode::ALL {
            for h in [5e-3, 2e-3] {
                let d = sampled(p, mode, h);
                let pr = discrete_crossing_prediction(p, mode, h)
                    .expect("ok")
                    .expect("crossing");
                assert!(pr.outward);
                assert_eq!(
                    d.steps,
                    pr.steps_real.floor() as usize + 1,
                    "{p:?} {mode} h={h}"
                );
                assert!(d.spectral_radius > 1.0 + SPECTRAL_TOLERANCE);
                assert!(
                    spectral_radius(p, mode, h, d.steps - 1).expect("ok")
                        <= 1.0 + SPECTRAL_TOLERANCE
                );
                if d.steps <= 400 {
                    let scan = discrete_critical_delay_scan(p, mode, h, d.steps + 5).expect("ok");
                    assert_eq!(scan, Some(d), "{p:?} {mode} h={h}");
                }
            }
        }
    }
}

#[test]
fn schur_cohn_screen_agrees_with_the_roots_at_every_step_delay() {
    let h = 5e-3;
    for p in &SETS {
        for mode in Mode::ALL {
            let d = sampled(p, mode, h);
            for n in 0..=(d.steps + 10).min(200) {
                let poly = reduced_characteristic_polynomial(p, mode, h, n).expect("valid");
                let rho = poly
                    .roots()
                    .expect("roots")
                    .iter()
                    .map(|z| z.norm())
                    .fold(0.0, f64::max);
                let screen = is_schur(&poly.scale_argument(1.0 + SPECTRAL_TOLERANCE));
                assert_eq!(
                    screen,
                    rho < 1.0 + SPECTRAL_TOLERANCE,
                    "{p:?} {mode} N={n} rho={rho}"
                );
                assert_eq!(
                    rho <= 1.0 + SPECTRAL_TOLERANCE,
                    n < d.steps,
                    "{p:?} {mode} N={n}"
                );
            }
        }
    }
}

/// `A(z) = m (z-1)^2 + h (b+Kd)(z-1) + h^2 Kp z`, `B(z) = h Kd (z-1) + h^2 Kp z`
/// at `z = e^{j theta}`, written out here from the brief's recurrence.
fn a_b(p: &PdParams, h: f64, theta: f64) -> (Complex, Complex) {
    let (m, b, kp, kd) = (p.mass_kg, p.damping_n_s_m, p.kp_n_m, p.kd_n_s_m);
    let s = (0.5 * theta).sin();
    let w = Complex::new(-2.0 * s * s, theta.sin());
    let z = Complex::from_polar(1.0, theta);
    (
        w * w.scale(m) + w.scale(h * (b + kd)) + z.scale(h * h * kp),
        w.scale(h * kd) + z.scale(h * h * kp),
    )
}

#[test]
fn unit_circle_crossing_solves_the_sampled_characteristic_equation() {
    for p in &SETS {
        for mode in Mode::ALL {
            let e = mode.sign();
            for h in [5e-3, 1e-3, 1e-5] {
                let pr = discrete_crossing_prediction(p, mode, h)
                    .expect("ok")
                    .expect("crossing");
                let (av, bv) = a_b(p, h, pr.theta_rad);
                assert!(
                    (av.norm() - bv.norm()).abs() <= 1e-12 * av.norm(),
                    "{p:?} {mode} h={h}"
                );
                let zn = Complex::from_polar(1.0, pr.steps_real * pr.theta_rad);
                assert!(
                    (zn * av + bv.scale(e)).norm() <= 1e-12 * av.norm(),
                    "{p:?} {mode} h={h}"
                );
                assert!((pr.delay_s - pr.steps_real * h).abs() <= 1e-15);
            }
            // The coefficient form used for root finding agrees with A, B.
            let (h, n) = (5e-3, 10);
            let chi = characteristic_polynomial(p, mode, h, n).expect("valid");
            let c = chi.coeffs();
            let a = Poly::new(c[n..].to_vec());
            let b = Poly::new(vec![c[0] * e, c[1] * e]);
            let (m, bb, kp, kd) = (p.mass_kg, p.damping_n_s_m, p.kp_n_m, p.kd_n_s_m);
            for theta in [0.01, 0.3, 1.0, 2.5, 3.1] {
                let z = Complex::from_polar(1.0, theta);
                let (av, bv) = a_b(p, h, theta);
                assert!(
                    (a.eval_complex(z) - av).norm() <= 1e-13,
                    "{p:?} theta={theta}"
                );
                assert!(
                    (b.eval_complex(z) - bv).norm() <= 1e-13,
                    "{p:?} theta={theta}"
                );
                // |A|^2 - |B|^2 = 2 y E(y) on the circle.
                let lhs = av.norm_sqr() - bv.norm_sqr();
                let y = 1.0 - theta.cos();
                let ey = 2.0 * m * (m - h * (bb + kd)) * y
                    + h * h * (bb * bb + 2.0 * bb * kd - 2.0 * m * kp)
                    + h * h * h * bb * kp;
                assert!(
                    (lhs - 2.0 * y * ey).abs() <= 1e-12 * lhs.abs().max(1e-12),
                    "{p:?} theta={theta}"
                );
            }
        }
    }
}

#[test]
fn sampled_loop_grows_at_the_spectral_radius() {
    let h = 5e-3;
    for p in &SETS {
        for mode in Mode::ALL {
            let d = sampled(p, mode, h);
            let w = continuous(p, mode).crossing_rad_s;
            let window = (3.0 * std::f64::consts::TAU / (w * h)).ceil() as usize;
            let start = match mode {
                Mode::Difference => [0.01, 0.0, -0.01, 0.0],
                Mode::Sum => [0.01, 0.0, 0.01, 0.0],
            };
            for n in [d.steps - 1, d.steps] {
                let rho = spectral_radius(p, mode, h, n).expect("ok");
                let steps = ((8.0 / rho.ln().abs()) as usize).clamp(20_000, 3_000_000);
                let rows = simulate(p, h, n, steps, start);
                let env = |lo: usize| {
                    rows[lo - window..lo]
                        .iter()
                        .map(|r| mode_of(mode, r, true).abs())
                        .fold(0.0, f64::max)
                };
                let (k1, k2) = (steps / 2, steps);
                let rate = (env(k2) / env(k1)).ln() / (k2 - k1) as f64;
                assert!(
                    (rate - rho.ln()).abs() <= 0.25 * rho.ln().abs(),
                    "{p:?} {mode} N={n}: measured ln growth/step {rate:e}, ln rho = {:e}",
                    rho.ln()
                );
            }
        }
    }
}

#[test]
fn sampled_delay_is_within_the_bound_for_all_sets() {
    for p in &SETS {
        for mode in Mode::ALL {
            let t = continuous(p, mode);
            for h in [1e-3, 2e-3, 5e-3] {
                let d = sampled(p, mode, h);
                let bound = discretisation_bound_s(p, mode, h).expect("ok");
                let err = d.critical_delay_s - t.critical_delay_s;
                assert!(
                    err.abs() <= bound,
                    "{p:?} {mode} h={h}: |{err:e}| > {bound:e}"
                );
            }
        }
    }
}

#[test]
fn first_order_coefficient_and_second_order_margin() {
    for p in &SETS {
        for mode in Mode::ALL {
            let t = continuous(p, mode);
            let c = discretisation_coefficient(p, mode)
                .expect("ok")
                .expect("crossing");
            let (w, ts) = (t.crossing_rad_s, t.critical_delay_s);
            for h in [1e-2, 5e-3, 1e-3, 1e-4, 1e-5] {
                let pr = discrete_crossing_prediction(p, mode, h)
                    .expect("ok")
                    .expect("crossing");
                let remainder = pr.delay_s - (ts - c * h);
                let margin = 0.5 * (w * h).powi(2) * (ts + 1.0 / w);
                // O(h^2), and well inside the margin of the bound.
                assert!(
                    remainder.abs() <= 0.3 * margin,
                    "{p:?} {mode} h={h}: {remainder:e} vs {margin:e}"
                );
            }
            // (nu_0 h - T*)/h -> -c.
            let h = 1e-6;
            let pr = discrete_crossing_prediction(p, mode, h)
                .expect("ok")
                .expect("crossing");
            assert!(
                ((pr.delay_s - ts) / h + c).abs() < 1e-3 * (1.0 + c.abs()),
                "{p:?} {mode}"
            );
        }
    }
}

#[test]
fn sampled_delay_converges_to_the_continuous_one() {
    // Small-N sets so the fine steps stay cheap: |T*_h - T*| <= bound -> 0.
    for (p, mode) in [
        (&SETS[1], Mode::Difference),
        (&SETS[3], Mode::Difference),
        (&SETS[3], Mode::Sum),
    ] {
        let t = continuous(p, mode).critical_delay_s;
        let mut last_bound = f64::INFINITY;
        for h in [5e-3, 1e-3, 5e-4, 2e-4, 1e-4] {
            let d = sampled(p, mode, h);
            let bound = discretisation_bound_s(p, mode, h).expect("ok");
            assert!(
                (d.critical_delay_s - t).abs() <= bound,
                "{p:?} {mode} h={h}"
            );
            assert!(bound < last_bound);
            last_bound = bound;
        }
        assert!(last_bound < 3e-4);
    }
}

#[test]
fn delay_independent_set_stays_stable_when_sampled() {
    for mode in Mode::ALL {
        for h in [1e-3, 5e-3] {
            assert_eq!(
                discrete_crossing_prediction(&DELAY_INDEPENDENT, mode, h).expect("ok"),
                None
            );
            assert_eq!(
                discrete_critical_delay(&DELAY_INDEPENDENT, mode, h).expect("ok"),
                None
            );
        }
        assert_eq!(
            discrete_critical_delay_scan(&DELAY_INDEPENDENT, mode, 5e-3, 300).expect("ok"),
            None
        );
        for n in [0, 1, 50, 300, 1000] {
            assert!(spectral_radius(&DELAY_INDEPENDENT, mode, 5e-3, n).expect("ok") <= 1.0);
        }
        assert!(matches!(
            discretisation_bound_s(&DELAY_INDEPENDENT, mode, 1e-3),
            Err(AnalysisError::NoCrossing)
        ));
    }
}

#[test]
fn bad_steps_are_rejected() {
    for h in [0.0, -1e-3, f64::NAN, f64::INFINITY] {
        match discrete_critical_delay(&SETS[0], Mode::Difference, h) {
            Err(AnalysisError::InvalidParameter { name, .. }) => assert_eq!(name, "step_s"),
            other => panic!("h={h}: {other:?}"),
        }
    }
}

#[test]
fn no_position_coupling_is_delay_independent_in_both_forms() {
    for p in [
        common::params(1.0, 0.5, 0.0, 2.0),
        common::params(1.0, 0.0, 0.0, 2.0),
    ] {
        for mode in Mode::ALL {
            let cont = critical_delay(&p, mode);
            if p.damping_n_s_m == 0.0 && mode == Mode::Sum {
                // Free undamped pair: two zero roots for every delay.
                assert!(matches!(cont, Err(AnalysisError::Degenerate(_))));
                assert!(matches!(
                    discrete_critical_delay(&p, mode, 1e-3),
                    Err(AnalysisError::Degenerate(_))
                ));
                continue;
            }
            assert_eq!(cont.expect("ok"), None, "{p:?} {mode}");
            assert_eq!(
                discrete_critical_delay(&p, mode, 1e-3).expect("ok"),
                None,
                "{p:?} {mode}"
            );
            assert_eq!(
                discrete_critical_delay_scan(&p, mode, 5e-3, 150).expect("ok"),
                None,
                "{p:?} {mode}"
            );
        }
    }
}

#[test]
fn step_too_large_for_the_local_loop_uses_the_scan() {
    // h = 0.5 s: the semi-implicit Euler local loop itself is unstable, so the
    // sampled system is unstable without any delay.
    let d = discrete_critical_delay(&SETS[0], Mode::Difference, 0.5)
        .expect("ok")
        .expect("unstable");
    assert_eq!(d.steps, 0);
    assert!(d.spectral_radius > 1.0);
}
