//! The power observers of eq. 9 (master) and eq. 10 (slave).
//!
//! Both are the same quadratic form. Writing `x = b·v`,
//!
//! ```text
//! eq. 9:  po_m = f²/b − (f − x)²/(2b) = (f² + 2fx − x²)/(2b)
//!             = −(x − (1+√2)·f)·(x − (1−√2)·f) / (2b)
//! eq. 10: po_s = b·v² − (f + x)²/(2b) = −(f² + 2fx − x²)/(2b) = −po_m(f, v)
//! ```
//!
//! We evaluate the factored form. Its sign is that of a product of two linear
//! factors, so the decision "po < 0" (which switches the controller on) is
//! not blurred by cancelling large squared terms, and no intermediate squares
//! a difference: with `|f|, |v| ≤ 1e100` and `b ∈ [1e-50, 1e50]` every
//! intermediate stays below ~1e250. It also shows the geometry: the master
//! port looks passive (`po_m ≥ 0`) exactly when `b·v_m` lies between
//! `(1−√2)·f_mc` and `(1+√2)·f_mc`; the slave port is its mirror image.

use core::f64::consts::SQRT_2;

/// Roots of `x² − 2fx − f² = 0` in units of `f`.
const ROOT_HI: f64 = 1.0 + SQRT_2;
const ROOT_LO: f64 = 1.0 - SQRT_2;

/// Eq. 9: master observer power (W in the caller's units), impedance causality.
///
/// `f_mc` is the received feedback force (positive resists positive `v_m`),
/// `v_m` the local velocity, `b > 0` the wave impedance. Pure arithmetic: the
/// caller bounds the inputs (the [`crate::MasterPc`] does) so nothing overflows.
pub fn master_observer_w(f_mc: f64, v_m: f64, b: f64) -> f64 {
    let x = b * v_m;
    -((x - ROOT_HI * f_mc) / (2.0 * b)) * (x - ROOT_LO * f_mc)
}

/// Eq. 10: slave observer power (W in the caller's units), admittance causality.
///
/// `f_s` is the measured force (positive resists positive motion), `v_sc` the
/// received commanded velocity, `b > 0` the wave impedance. Algebraically
/// `po_s(f, v) = −po_m(f, v)`, which makes the delay-free channel lossless:
/// with `f_mc = f_s` and `v_sc = v_m` the two observers sum to zero (eq. 8).
pub fn slave_observer_w(f_s: f64, v_sc: f64, b: f64) -> f64 {
    let x = b * v_sc;
    ((x - ROOT_HI * f_s) / (2.0 * b)) * (x - ROOT_LO * f_s)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// Eq. 9 exactly as printed in the paper.
    fn eq9_paper(f: f64, v: f64, b: f64) -> f64 {
        f * f / b - (f - b * v) * (f - b * v) / (2.0 * b)
    }
    /// Eq. 9 expanded.
    fn eq9_expanded(f: f64, v: f64, b: f64) -> f64 {
        f * f / (2.0 * b) + f * v - b * v * v / 2.0
    }
    /// Eq. 10 exactly as printed in the paper.
    fn eq10_paper(f: f64, v: f64, b: f64) -> f64 {
        b * v * v - (f + b * v) * (f + b * v) / (2.0 * b)
    }

    fn close(a: f64, e: f64, scale: f64) -> bool {
        (a - e).abs() <= 1e-12 * scale
    }

    #[test]
    fn eq9_hand_values() {
        // f=2, v=1, b=4: 4/4 − (2−4)²/8 = 1 − 0.5 = 0.5
        assert!(close(master_observer_w(2.0, 1.0, 4.0), 0.5, 1.0));
        // f=0: −b v²/2 = −(80·0.25)/2 = −10
        assert!(close(master_observer_w(0.0, -0.5, 80.0), -10.0, 10.0));
        // v=0: f²/(2b) = 9/10 = 0.9
        assert!(close(master_observer_w(3.0, 0.0, 5.0), 0.9, 1.0));
        // f = b v: po = f²/b = b v² = 80·0.01 = 0.8
        assert!(close(master_observer_w(8.0, 0.1, 80.0), 0.8, 1.0));
        // force pulling along the motion (f=−bv): −b v² = −0.8
        assert!(close(master_observer_w(-8.0, 0.1, 80.0), -0.8, 1.0));
    }

    #[test]
    fn eq10_hand_values() {
        // f=2, v=1, b=4: 4 − (2+4)²/8 = 4 − 4.5 = −0.5
        assert!(close(slave_observer_w(2.0, 1.0, 4.0), -0.5, 1.0));
        // f=0: b v²/2 = 5·4/2 = 10
        assert!(close(slave_observer_w(0.0, 2.0, 5.0), 10.0, 10.0));
        // v=0: −f²/(2b) = −9/10
        assert!(close(slave_observer_w(3.0, 0.0, 5.0), -0.9, 1.0));
        // f = −b v (slave pushed along its motion): b v² = 5·4 = 20
        assert!(close(slave_observer_w(-10.0, 2.0, 5.0), 20.0, 20.0));
    }

    #[test]
    fn roots_are_where_sign_flips() {
        let b = 80.0;
        let f = 3.0;
        let v_hi = ROOT_HI * f / b;
        let v_lo = ROOT_LO * f / b;
        assert!(master_observer_w(f, v_hi, b).abs() < 1e-14);
        assert!(master_observer_w(f, v_lo, b).abs() < 1e-14);
        assert!(master_observer_w(f, 0.5 * (v_hi + v_lo), b) > 0.0);
        assert!(master_observer_w(f, v_hi * 1.01, b) < 0.0);
        assert!(master_observer_w(f, v_lo * 1.01, b) < 0.0);
    }

    proptest! {
        #[test]
        fn factored_equals_paper_and_expanded_forms(
            f in -1e6f64..1e6, v in -1e3f64..1e3, b in 1e-3f64..1e3,
        ) {
            let scale = f * f / b + b * v * v + 1e-300;
            let m = master_observer_w(f, v, b);
            prop_assert!(close(m, eq9_paper(f, v, b), scale));
            prop_assert!(close(m, eq9_expanded(f, v, b), scale));
            let s = slave_observer_w(f, v, b);
            prop_assert!(close(s, eq10_paper(f, v, b), scale));
        }

        #[test]
        fn delay_free_channel_is_lossless(
            f in -1e6f64..1e6, v in -1e3f64..1e3, b in 1e-3f64..1e3,
        ) {
            // eq. 8 with F_mc = F_s and v_sc = v_m.
            let scale = f * f / b + b * v * v + 1e-300;
            let sum = master_observer_w(f, v, b) + slave_observer_w(f, v, b);
            prop_assert!(sum.abs() <= 1e-12 * scale);
        }
    }
}
