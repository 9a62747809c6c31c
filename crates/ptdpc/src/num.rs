//! Input sanitising and saturation, so every step output stays finite.
//!
//! The bounds are far outside any physical signal; they exist only so that
//! products such as `f²/b` or `po / v` can never overflow to infinity.

/// Forces, velocities and received energies are clamped to ±this.
pub(crate) const SIGNAL_LIMIT: f64 = 1e100;
/// `b` is clamped into `[B_MIN, B_MAX]`; with [`SIGNAL_LIMIT`] this bounds
/// `f²/b` and `b·v²` by 1e250.
pub(crate) const B_MIN: f64 = 1e-50;
pub(crate) const B_MAX: f64 = 1e50;
/// Longest step accepted; longer steps are clamped (energy per step ≤ 1e206).
pub(crate) const DT_MAX_S: f64 = 1e6;
/// Controller corrections (`f_pc`, `v_pc`, `gain·v_pc`) saturate at ±this.
pub(crate) const OUTPUT_LIMIT: f64 = 1e150;
/// Cumulative energies saturate at ±this, so a sum of three stays finite.
pub(crate) const ENERGY_LIMIT_J: f64 = 1e300;

/// Clamped signal, or 0 with `*ok = false` when non-finite.
pub(crate) fn signal(x: f64, ok: &mut bool) -> f64 {
    if x.is_finite() {
        x.clamp(-SIGNAL_LIMIT, SIGNAL_LIMIT)
    } else {
        *ok = false;
        0.0
    }
}

/// Step length in `[0, DT_MAX_S]`; non-finite is 0 and flags the step.
/// A negative step is taken as 0 (time does not run backwards) without
/// flagging: it integrates nothing and cannot drive the energy controller.
pub(crate) fn dt_s(x: f64, ok: &mut bool) -> f64 {
    if x.is_finite() {
        x.clamp(0.0, DT_MAX_S)
    } else {
        *ok = false;
        0.0
    }
}

/// A received cumulative energy in `[0, ENERGY_LIMIT_J]`, `None` if non-finite.
pub(crate) fn energy_j(x: f64) -> Option<f64> {
    x.is_finite().then(|| x.clamp(0.0, ENERGY_LIMIT_J))
}

/// `b` for the observers, `None` when it is not a positive finite number.
pub(crate) fn impedance(b: f64) -> Option<f64> {
    (b.is_finite() && b > 0.0).then(|| b.clamp(B_MIN, B_MAX))
}

/// An activation threshold: negative means 0, NaN means "never act".
/// The caller still requires `|x| > guard`, so `x = 0` never divides.
pub(crate) fn guard(g: f64) -> f64 {
    if g.is_nan() {
        f64::INFINITY
    } else {
        g.max(0.0)
    }
}

/// A gain that cannot make the controller active: NaN or negative → 0.
pub(crate) fn gain(g: f64) -> f64 {
    if g.is_nan() {
        0.0
    } else {
        g.clamp(0.0, OUTPUT_LIMIT)
    }
}

/// Saturate a controller correction (±inf from an overflowing quotient
/// becomes ±[`OUTPUT_LIMIT`], keeping its sign; NaN cannot arise but maps to 0).
pub(crate) fn output(x: f64) -> f64 {
    if x.is_nan() {
        0.0
    } else {
        x.clamp(-OUTPUT_LIMIT, OUTPUT_LIMIT)
    }
}

/// Saturating energy accumulation (both operands within ±ENERGY_LIMIT_J).
pub(crate) fn add_j(acc: f64, de: f64) -> f64 {
    (acc + de).clamp(-ENERGY_LIMIT_J, ENERGY_LIMIT_J)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn non_finite_signal_is_zero_and_flags() {
        let mut ok = true;
        assert_eq!(signal(f64::NAN, &mut ok), 0.0);
        assert!(!ok);
        let mut ok = true;
        assert_eq!(signal(f64::NEG_INFINITY, &mut ok), 0.0);
        assert!(!ok);
        let mut ok = true;
        assert_eq!(signal(-1e200, &mut ok), -SIGNAL_LIMIT);
        assert_eq!(signal(3.5, &mut ok), 3.5);
        assert!(ok);
    }

    #[test]
    fn dt_clamps_and_flags_only_non_finite() {
        let mut ok = true;
        assert_eq!(dt_s(-1.0, &mut ok), 0.0);
        assert_eq!(dt_s(1e9, &mut ok), DT_MAX_S);
        assert!(ok);
        assert_eq!(dt_s(f64::INFINITY, &mut ok), 0.0);
        assert!(!ok);
    }

    #[test]
    fn guards_and_gains() {
        assert_eq!(guard(f64::NAN), f64::INFINITY);
        assert_eq!(guard(-2.0), 0.0);
        assert_eq!(gain(-2.0), 0.0);
        assert_eq!(gain(f64::NAN), 0.0);
        assert_eq!(gain(2.0), 2.0);
        assert_eq!(impedance(0.0), None);
        assert_eq!(impedance(-5.0), None);
        assert_eq!(impedance(f64::INFINITY), None);
        assert_eq!(impedance(1e-80), Some(B_MIN));
        assert_eq!(impedance(80.0), Some(80.0));
    }

    #[test]
    fn output_saturates_keeping_sign() {
        assert_eq!(output(f64::INFINITY), OUTPUT_LIMIT);
        assert_eq!(output(f64::NEG_INFINITY), -OUTPUT_LIMIT);
        assert_eq!(output(f64::NAN), 0.0);
        assert_eq!(add_j(ENERGY_LIMIT_J, ENERGY_LIMIT_J), ENERGY_LIMIT_J);
        assert_eq!(energy_j(-3.0), Some(0.0));
        assert_eq!(energy_j(f64::NAN), None);
    }
}
