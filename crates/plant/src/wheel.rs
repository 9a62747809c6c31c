//! The 1-DOF haptic steering wheel (master device).

use crate::error::{PlantError, non_negative, or_zero, positive};

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WheelParams {
    /// Paper: 0.0286 kg m^2.
    pub inertia_kg_m2: f64,
    /// Bearing and motor viscous friction (Nm s/rad).
    pub viscous_nm_s_rad: f64,
    /// Motor peak torque; the feedback torque is clamped to it. Paper: 5.2 Nm.
    pub motor_torque_limit_nm: f64,
}

impl Default for WheelParams {
    /// Inertia and motor peak from the paper. Viscous friction is not given;
    /// 0.02 Nm s/rad is typical of two axial bearings plus a directly coupled
    /// brushless motor's damping, and gives a coast-down time constant J/c of
    /// about 1.4 s: a free wheel keeps spinning noticeably, as such rigs do.
    fn default() -> Self {
        Self {
            inertia_kg_m2: 0.0286,
            viscous_nm_s_rad: 0.02,
            motor_torque_limit_nm: 5.2,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct WheelState {
    pub x_rad: f64,
    pub v_rad_s: f64,
}

/// J a = f_h - motor - c v, with motor = clamp(f_fb, ±limit).
#[derive(Debug, Clone, PartialEq)]
pub struct Wheel {
    params: WheelParams,
    state: WheelState,
}

impl Wheel {
    pub fn new(params: WheelParams) -> Result<Self, PlantError> {
        positive("wheel.inertia_kg_m2", params.inertia_kg_m2)?;
        non_negative("wheel.viscous_nm_s_rad", params.viscous_nm_s_rad)?;
        non_negative("wheel.motor_torque_limit_nm", params.motor_torque_limit_nm)?;
        Ok(Self {
            params,
            state: WheelState::default(),
        })
    }

    pub fn params(&self) -> &WheelParams {
        &self.params
    }

    pub fn state(&self) -> WheelState {
        self.state
    }

    /// Back to rest at the centre.
    pub fn reset(&mut self) {
        self.state = WheelState::default();
    }

    /// Advance by `dt_s` under hand torque `f_h_nm` and feedback torque
    /// `f_fb_nm` (positive feedback opposes positive motion). Returns the new
    /// state and the motor torque actually applied (f_fb after the peak-torque
    /// clamp, same sign convention).
    ///
    /// Semi-implicit Euler (velocity first, then position with the new
    /// velocity) with the viscous term taken implicitly, so it stays stable
    /// for any step. Non-finite torques count as 0, a non-finite or
    /// non-positive `dt_s` leaves the state unchanged.
    #[inline]
    pub fn step(&mut self, f_h_nm: f64, f_fb_nm: f64, dt_s: f64) -> (WheelState, f64) {
        let p = &self.params;
        let limit = p.motor_torque_limit_nm;
        let motor_nm = crate::limited(f_fb_nm, limit);
        let dt_s = or_zero(dt_s);
        if dt_s <= 0.0 {
            return (self.state, motor_nm);
        }
        let WheelState { x_rad, v_rad_s } = self.state;
        let impulse = (or_zero(f_h_nm) - motor_nm) * dt_s / p.inertia_kg_m2;
        let v_new = (v_rad_s + impulse) / (1.0 + p.viscous_nm_s_rad * dt_s / p.inertia_kg_m2);
        let x_new = x_rad + v_new * dt_s;
        // Absurd but finite inputs could overflow; never store a non-finite state.
        if v_new.is_finite() && x_new.is_finite() {
            self.state = WheelState {
                x_rad: x_new,
                v_rad_s: v_new,
            };
        }
        (self.state, motor_nm)
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may unwrap (workspace rule)
mod tests {
    use super::*;

    fn wheel() -> Wheel {
        Wheel::new(WheelParams::default()).unwrap()
    }

    #[test]
    fn constant_torque_accelerates_at_f_over_j() {
        let mut w = wheel();
        let dt = 1e-3;
        let (s, motor) = w.step(1.0, 0.0, dt);
        assert_eq!(motor, 0.0);
        let a = s.v_rad_s / dt;
        let expected = 1.0 / 0.0286;
        assert!((a - expected).abs() / expected < 1e-3, "a = {a}");
        // Semi-implicit Euler: after n steps v = n a dt, x = a dt² n(n+1)/2
        // (friction still negligible over 10 ms).
        for _ in 0..9 {
            w.step(1.0, 0.0, dt);
        }
        let x = w.state().x_rad;
        let x_euler = expected * dt * dt * 55.0;
        assert!(
            (x - x_euler).abs() / x_euler < 1e-2,
            "x = {x}, expected {x_euler}"
        );
    }

    #[test]
    fn feedback_opposes_motion() {
        let mut w = wheel();
        let (s, motor) = w.step(0.0, 1.0, 1e-3);
        assert_eq!(motor, 1.0);
        assert!(s.v_rad_s < 0.0);
    }

    #[test]
    fn viscous_decay_matches_exponential() {
        let mut w = wheel();
        // Spin up with a short torque pulse, then coast 1 s.
        w.step(2.86, 0.0, 0.1);
        let v0 = w.state().v_rad_s;
        assert!(v0 > 9.0);
        for _ in 0..1000 {
            w.step(0.0, 0.0, 1e-3);
        }
        let v = w.state().v_rad_s;
        let expected = v0 * (-0.02 / 0.0286_f64).exp();
        assert!(
            (v - expected).abs() / expected < 1e-3,
            "v {v} vs {expected}"
        );
    }

    #[test]
    fn motor_torque_clamped_to_peak() {
        let mut w = wheel();
        let (_, motor) = w.step(0.0, 50.0, 1e-3);
        assert_eq!(motor, 5.2);
        let (_, motor) = w.step(0.0, -50.0, 1e-3);
        assert_eq!(motor, -5.2);
        // The clamped torque is what moves the wheel.
        let mut a = wheel();
        let mut b = wheel();
        a.step(0.0, 50.0, 1e-3);
        b.step(0.0, 5.2, 1e-3);
        assert_eq!(a.state(), b.state());
    }

    #[test]
    fn non_finite_inputs_never_nan() {
        let mut w = wheel();
        w.step(1.0, 0.0, 1e-3);
        let before = w.state();
        let (s, motor) = w.step(f64::NAN, f64::INFINITY, 1e-3);
        assert_eq!(motor, 0.0);
        assert!(s.x_rad.is_finite() && s.v_rad_s.is_finite());
        assert_eq!(w.step(1.0, 0.0, f64::NAN).0, w.state());
        let (s, _) = w.step(1e308, -1e308, 1e308);
        assert!(s.x_rad.is_finite() && s.v_rad_s.is_finite());
        assert!(before.v_rad_s > 0.0);
        w.reset();
        assert_eq!(w.state(), WheelState::default());
    }

    #[test]
    fn rejects_zero_inertia() {
        let e = Wheel::new(WheelParams {
            inertia_kg_m2: 0.0,
            ..WheelParams::default()
        })
        .unwrap_err();
        assert!(e.to_string().contains("wheel.inertia_kg_m2"), "{e}");
    }
}
