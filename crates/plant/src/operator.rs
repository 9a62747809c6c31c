//! Human operator model: a PID on the wheel angle (paper section IV-A).

use crate::error::{PlantError, non_negative, or_zero};

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OperatorParams {
    /// Paper: 5.
    pub kp: f64,
    /// Paper: 1.
    pub ki: f64,
    /// Paper: 0.9.
    pub kd: f64,
    /// Largest torque a hand puts on the wheel (Nm); the PID output is clamped.
    pub torque_limit_nm: f64,
    /// Anti-windup: the integral term is clamped to this (Nm).
    pub integral_limit_nm: f64,
}

impl Default for OperatorParams {
    /// Gains from the paper. The paper gives no limits; 5 Nm is a firm
    /// one-handed grip on a small wheel and about the motor's 5.2 Nm peak, so
    /// the "hand" can just overpower full feedback. 2 Nm of integral keeps
    /// the I term a trim for steady road load, not a second controller that
    /// winds up during long feedback-dominated stretches.
    fn default() -> Self {
        Self {
            kp: 5.0,
            ki: 1.0,
            kd: 0.9,
            torque_limit_nm: 5.0,
            integral_limit_nm: 2.0,
        }
    }
}

/// PID operator. F_h = Kp e + Ki ∫e + Kd ė with e = x_hd - x_m.
#[derive(Debug, Clone, PartialEq)]
pub struct Operator {
    params: OperatorParams,
    /// Ki ∫e dt, kept in Nm so the anti-windup clamp applies directly and a
    /// zero Ki needs no special case.
    integral_nm: f64,
}

impl Operator {
    pub fn new(params: OperatorParams) -> Result<Self, PlantError> {
        non_negative("operator.kp", params.kp)?;
        non_negative("operator.ki", params.ki)?;
        non_negative("operator.kd", params.kd)?;
        non_negative("operator.torque_limit_nm", params.torque_limit_nm)?;
        non_negative("operator.integral_limit_nm", params.integral_limit_nm)?;
        Ok(Self {
            params,
            integral_nm: 0.0,
        })
    }

    pub fn params(&self) -> &OperatorParams {
        &self.params
    }

    /// Current integral term (Nm).
    pub fn integral_nm(&self) -> f64 {
        self.integral_nm
    }

    /// One operator update; returns the hand torque F_h (Nm).
    ///
    /// ė uses the measured wheel velocity instead of differencing e, so a
    /// jump in x_hd (sawtooth, step) gives no derivative kick. Non-finite
    /// inputs count as 0 and a non-finite or negative `dt_s` as 0, so the
    /// integral never becomes NaN.
    #[inline]
    pub fn step(
        &mut self,
        x_hd_rad: f64,
        x_hd_rate_rad_s: f64,
        x_m_rad: f64,
        v_m_rad_s: f64,
        dt_s: f64,
    ) -> f64 {
        let p = &self.params;
        let e = or_zero(x_hd_rad) - or_zero(x_m_rad);
        let e_dot = or_zero(x_hd_rate_rad_s) - or_zero(v_m_rad_s);
        let dt_s = or_zero(dt_s).max(0.0);
        let integral = self.integral_nm + p.ki * e * dt_s;
        // Finite inputs can still overflow (inf saturates in the clamp; NaN
        // from inf - inf keeps the old value).
        if !integral.is_nan() {
            self.integral_nm = integral.clamp(-p.integral_limit_nm, p.integral_limit_nm);
        }
        let f_h_nm = p.kp * e + self.integral_nm + p.kd * e_dot;
        if f_h_nm.is_nan() {
            0.0
        } else {
            f_h_nm.clamp(-p.torque_limit_nm, p.torque_limit_nm)
        }
    }

    /// Forget the integral (new run).
    pub fn reset(&mut self) {
        self.integral_nm = 0.0;
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may unwrap (workspace rule)
mod tests {
    use super::*;

    fn op(kp: f64, ki: f64, kd: f64) -> Operator {
        Operator::new(OperatorParams {
            kp,
            ki,
            kd,
            torque_limit_nm: 100.0,
            integral_limit_nm: 2.0,
        })
        .unwrap()
    }

    #[test]
    fn defaults_are_the_papers_gains() {
        let p = OperatorParams::default();
        assert_eq!((p.kp, p.ki, p.kd), (5.0, 1.0, 0.9));
        assert!(Operator::new(p).is_ok());
    }

    #[test]
    fn proportional_only() {
        let mut o = op(5.0, 0.0, 0.0);
        assert!((o.step(0.2, 0.0, 0.05, 0.0, 1e-3) - 0.75).abs() < 1e-12);
        assert!((o.step(-0.1, 3.0, 0.1, -7.0, 1e-3) + 1.0).abs() < 1e-12);
        assert_eq!(o.integral_nm(), 0.0);
    }

    #[test]
    fn integral_accumulates_then_clamps() {
        let mut o = op(0.0, 1.0, 0.0);
        // e = 0.5 rad for 1 s at 1 kHz: Ki ∫e = 0.5 Nm.
        let mut f = 0.0;
        for _ in 0..1000 {
            f = o.step(0.5, 0.0, 0.0, 0.0, 1e-3);
        }
        assert!((f - 0.5).abs() < 1e-9, "{f}");
        // Another 10 s would reach 5.5 Nm without anti-windup.
        for _ in 0..10_000 {
            f = o.step(0.5, 0.0, 0.0, 0.0, 1e-3);
        }
        assert_eq!(f, 2.0);
        assert_eq!(o.integral_nm(), 2.0);
        // Unwinds at once when the error reverses (no stored excess).
        let f = o.step(-0.5, 0.0, 0.0, 0.0, 1e-3);
        assert!((f - 1.9995).abs() < 1e-12, "{f}");
        o.reset();
        assert_eq!(o.integral_nm(), 0.0);
    }

    #[test]
    fn derivative_uses_rates_not_differences() {
        let mut o = op(0.0, 0.0, 0.9);
        assert!((o.step(0.0, 1.0, 0.0, 0.4, 1e-3) - 0.54).abs() < 1e-12);
        // A jump in x_hd with equal rates gives no kick.
        assert_eq!(o.step(0.25, 0.0, -0.25, 0.0, 1e-3), 0.0);
    }

    #[test]
    fn output_clamped_to_torque_limit() {
        let mut o = Operator::new(OperatorParams::default()).unwrap();
        assert_eq!(o.step(10.0, 0.0, 0.0, 0.0, 1e-3), 5.0);
        o.reset();
        assert_eq!(o.step(-10.0, 0.0, 0.0, 0.0, 1e-3), -5.0);
    }

    #[test]
    fn non_finite_inputs_never_poison_state() {
        let mut o = Operator::new(OperatorParams::default()).unwrap();
        let f = o.step(f64::NAN, f64::INFINITY, 0.0, f64::NAN, f64::NAN);
        assert_eq!(f, 0.0);
        assert_eq!(o.integral_nm(), 0.0);
        // Overflowing error saturates rather than vanishing.
        let f = o.step(1e308, 0.0, -1e308, 0.0, 1e308);
        assert_eq!((f, o.integral_nm()), (5.0, 2.0));
        assert!(o.step(0.1, 0.0, 0.0, 0.0, 1e-3).is_finite());
    }

    #[test]
    fn rejects_negative_gain() {
        let e = Operator::new(OperatorParams {
            kd: -0.9,
            ..OperatorParams::default()
        })
        .unwrap_err();
        assert!(e.to_string().contains("operator.kd"), "{e}");
    }
}
