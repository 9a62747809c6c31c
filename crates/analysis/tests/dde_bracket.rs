//! Time-domain bracket of the continuous critical delay: the two-mass DDE
//! (not the mode equations) integrated by RK4 with a history buffer,
//! `dt ~ 1e-5` with the delay an exact multiple of it, is stable 5 % below
//! `T*` and unstable 5 % above, with the envelope growth rate within 30 % of
//! `Re(ds/dT) (T - T*)`. Antisymmetric initial positions excite only the
//! difference mode, symmetric ones only the sum mode (the two sides then
//! compute bitwise mirrored/identical values).

mod common;

use analysis::{Mode, PdParams, critical_delay};
use common::SETS;

/// Integrates master and slave for `duration` s with one-way delay `delay`
/// from rest at `x_m = 0.01`, `x_s = +-0.01` (zero history before `t = 0`)
/// and returns the max of `|v_m -+ v_s|` over `[t1 - window, t1]` and
/// `[t2 - window, t2]`, `t1 = duration / 2`, `t2 = duration`.
fn envelopes(p: &PdParams, mode: Mode, delay: f64, duration: f64, window: f64) -> (f64, f64) {
    let (m, b, kp, kd) = (p.mass_kg, p.damping_n_s_m, p.kp_n_m, p.kd_n_s_m);
    let lag = ((delay / 1e-5).round() as usize).max(1);
    let h = delay / lag as f64;
    let steps = (duration / h).ceil() as usize;
    let sign = match mode {
        Mode::Difference => -1.0,
        Mode::Sum => 1.0,
    };
    // ring[n mod (lag+1)] = [x_m, v_m, a_m, x_s, v_s, a_s] at grid n.
    let mut ring = vec![[0.0_f64; 6]; lag + 1];
    let get = |ring: &[[f64; 6]], n: isize| -> [f64; 6] {
        if n < 0 {
            [0.0; 6]
        } else {
            ring[n as usize % (lag + 1)]
        }
    };
    // State [x_m, v_m, x_s, v_s]; delayed d = [x_m, v_m, x_s, v_s](t - T).
    let f = |y: [f64; 4], d: [f64; 4]| -> [f64; 4] {
        let am = (kp * (d[2] - y[0]) + kd * (d[3] - y[1]) - b * y[1]) / m;
        let a_s = (kp * (d[0] - y[2]) + kd * (d[1] - y[3]) - b * y[3]) / m;
        [y[1], am, y[3], a_s]
    };
    let at = |g: [f64; 6]| [g[0], g[1], g[3], g[4]];
    let mid = |g0: [f64; 6], g1: [f64; 6]| {
        // Cubic Hermite at the midpoint: (f0 + f1)/2 + h (f0' - f1')/8.
        let hm = |f0: f64, d0: f64, f1: f64, d1: f64| 0.5 * (f0 + f1) + h * (d0 - d1) / 8.0;
        [
            hm(g0[0], g0[1], g1[0], g1[1]),
            hm(g0[1], g0[2], g1[1], g1[2]),
            hm(g0[3], g0[4], g1[3], g1[4]),
            hm(g0[4], g0[5], g1[4], g1[5]),
        ]
    };
    let add = |y: [f64; 4], k: [f64; 4], s: f64| {
        [
            y[0] + s * k[0],
            y[1] + s * k[1],
            y[2] + s * k[2],
            y[3] + s * k[3],
        ]
    };
    let mut y = [0.01, 0.0, 0.01 * sign, 0.0];
    let a0 = f(y, [0.0; 4]);
    ring[0] = [y[0], y[1], a0[1], y[2], y[3], a0[3]];
    let (t1, t2) = (0.5 * duration, duration);
    let (mut e1, mut e2) = (0.0_f64, 0.0_f64);
    for n in 0..steps {
        let g0 = get(&ring, n as isize - lag as isize);
        let g1 = get(&ring, n as isize + 1 - lag as isize);
        let (d0, d1, dm) = (at(g0), at(g1), mid(g0, g1));
        let k1 = f(y, d0);
        let k2 = f(add(y, k1, 0.5 * h), dm);
        let k3 = f(add(y, k2, 0.5 * h), dm);
        let k4 = f(add(y, k3, h), d1);
        for i in 0..4 {
            y[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
        let a = f(y, d1);
        ring[(n + 1) % (lag + 1)] = [y[0], y[1], a[1], y[2], y[3], a[3]];
        let t = (n + 1) as f64 * h;
        let w = (y[1] + sign * y[3]).abs();
        if t > t1 - window && t <= t1 {
            e1 = e1.max(w);
        }
        if t > t2 - window {
            e2 = e2.max(w);
        }
    }
    (e1, e2)
}

fn bracket(p: &PdParams) {
    for mode in Mode::ALL {
        let c = critical_delay(p, mode).expect("ok").expect("finite");
        let qp = p.quasi_polynomial(mode).expect("valid");
        let slope = qp.re_ds_dt(c.crossing_rad_s, c.critical_delay_s);
        let period = std::f64::consts::TAU / c.crossing_rad_s;
        for factor in [0.95, 1.05] {
            let delay = factor * c.critical_delay_s;
            let predicted = slope * (delay - c.critical_delay_s);
            let duration = (5.0 / predicted.abs()).clamp(40.0 * period, 250.0);
            let (e1, e2) = envelopes(p, mode, delay, duration, 3.0 * period);
            let measured = (e2 / e1).ln() / (0.5 * duration);
            eprintln!(
                "{mode} {factor}: measured {measured:.5}/s predicted {predicted:.5}/s over {duration:.1} s"
            );
            assert!(
                measured * predicted > 0.0 && (measured - predicted).abs() <= 0.3 * predicted.abs(),
                "{p:?} {mode} T = {factor} T*: growth rate {measured:.4}/s, predicted {predicted:.4}/s \
                 (envelopes {e1:.3e} -> {e2:.3e} over {duration:.1} s)"
            );
        }
    }
}

#[test]
fn dde_brackets_set_0() {
    bracket(&SETS[0]);
}

#[test]
fn dde_brackets_set_1() {
    bracket(&SETS[1]);
}

#[test]
fn dde_brackets_set_2() {
    bracket(&SETS[2]);
}

#[test]
fn dde_brackets_set_3_kd_zero() {
    bracket(&SETS[3]);
}
