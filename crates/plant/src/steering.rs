//! The vehicle's front steering: a rate-limited servo that tracks the
//! commanded angle, inside the mechanical limit.

use crate::error::{PlantError, finite, non_negative, or_zero, positive};

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SteeringParams {
    /// Mechanical limit. Paper: 0.3 rad.
    pub limit_rad: f64,
    /// Servo slew-rate limit (rad/s).
    pub rate_limit_rad_s: f64,
    /// First-order servo time constant (s).
    pub time_constant_s: f64,
    /// Internal integration step of `advance` (s).
    pub physics_step_s: f64,
    /// Forward speed when commands flow. Paper: 0.2 m/s.
    pub speed_m_s: f64,
}

impl Default for SteeringParams {
    /// Limit and speed from the paper. The servo itself is not described:
    /// 0.15 s is the time constant of a small vehicle's steering actuator
    /// (well inside the 10 s swerve, yet slow next to the 1 kHz master), and
    /// 0.6 rad/s lets full lock-to-lock (0.6 rad) take about a second, while
    /// the paper's swerve needs only 4·0.25/10 = 0.1 rad/s. A 1 ms physics
    /// step is 150 steps per time constant and matches the master rate.
    fn default() -> Self {
        Self {
            limit_rad: 0.3,
            rate_limit_rad_s: 0.6,
            time_constant_s: 0.15,
            physics_step_s: 1e-3,
            speed_m_s: 0.2,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SteeringState {
    pub x_a_rad: f64,
    pub v_a_rad_s: f64,
    pub speed_m_s: f64,
}

/// Forward-speed lag (s). Not in the paper; the RobuCAR's wheel-velocity loop
/// reaches a commanded 0.2 m/s in about a second, i.e. a ~0.5 s first-order
/// lag. A constant rather than a parameter because speed does not enter the
/// road-force model; it is tracked for telemetry and context.
pub const SPEED_TIME_CONSTANT_S: f64 = 0.5;

/// Bound on substeps per `advance`, so a huge `dt_s` (e.g. after a stall)
/// costs bounded time; beyond it the substeps grow uniformly longer, which
/// the exact exponential update tolerates.
pub const MAX_SUBSTEPS: u64 = 100_000;

/// Steering servo plus forward speed.
#[derive(Debug, Clone)]
pub struct Steering {
    params: SteeringParams,
    state: SteeringState,
    /// The two decays of the last substep length: substeps are nearly all
    /// `physics_step_s` long, and two `exp` per substep were most of the
    /// slave's cost. Same values as computing them afresh.
    decays: Option<SubstepDecays>,
}

#[derive(Debug, Clone, Copy)]
struct SubstepDecays {
    h_s: f64,
    servo: f64,
    speed_gain: f64,
}

/// Equal when the model is: same parameters and state (the cache is not
/// part of the model).
impl PartialEq for Steering {
    fn eq(&self, other: &Self) -> bool {
        self.params == other.params && self.state == other.state
    }
}

impl Steering {
    pub fn new(params: SteeringParams) -> Result<Self, PlantError> {
        positive("steering.limit_rad", params.limit_rad)?;
        positive("steering.rate_limit_rad_s", params.rate_limit_rad_s)?;
        // 0 is allowed: an ideal servo, limited only by its slew rate.
        non_negative("steering.time_constant_s", params.time_constant_s)?;
        positive("steering.physics_step_s", params.physics_step_s)?;
        finite("steering.speed_m_s", params.speed_m_s)?;
        Ok(Self {
            params,
            state: SteeringState::default(),
            decays: None,
        })
    }

    pub fn params(&self) -> &SteeringParams {
        &self.params
    }

    pub fn state(&self) -> SteeringState {
        self.state
    }

    /// Centred and stopped.
    pub fn reset(&mut self) {
        self.state = SteeringState::default();
    }

    /// Advance by `dt_s` toward `x_cmd_rad` (clamped to the mechanical limit)
    /// while the speed follows `speed_cmd_m_s`. Integrates in substeps of
    /// `physics_step_s`, the last one shorter when `dt_s` is not a multiple.
    ///
    /// A non-finite angle command holds the current angle; a non-finite speed
    /// command means stop (the safe reading of a corrupt command). A
    /// non-finite or non-positive `dt_s` changes nothing.
    pub fn advance(&mut self, x_cmd_rad: f64, speed_cmd_m_s: f64, dt_s: f64) -> SteeringState {
        let dt_s = or_zero(dt_s);
        if dt_s <= 0.0 {
            return self.state;
        }
        let limit = self.params.limit_rad;
        let target_rad = if x_cmd_rad.is_finite() {
            x_cmd_rad.clamp(-limit, limit)
        } else {
            self.state.x_a_rad
        };
        let speed_cmd = or_zero(speed_cmd_m_s);

        let step = self.params.physics_step_s;
        // The tolerance keeps 0.2 / 0.001 = 200.00000000000003 at 200 steps.
        let wanted = (dt_s / step - 1e-9).ceil().max(1.0);
        if wanted > MAX_SUBSTEPS as f64 {
            let h = dt_s / MAX_SUBSTEPS as f64;
            for _ in 0..MAX_SUBSTEPS {
                self.substep(target_rad, speed_cmd, h);
            }
        } else {
            let n = wanted as u64;
            for _ in 1..n {
                self.substep(target_rad, speed_cmd, step);
            }
            let last = dt_s - (n - 1) as f64 * step;
            if last > 0.0 {
                self.substep(target_rad, speed_cmd, last);
            }
        }
        self.state
    }

    fn decays_for(&mut self, h_s: f64) -> SubstepDecays {
        match self.decays {
            Some(d) if d.h_s.to_bits() == h_s.to_bits() => d,
            _ => {
                let d = SubstepDecays {
                    h_s,
                    servo: (-h_s / self.params.time_constant_s).exp(),
                    speed_gain: 1.0 - (-h_s / SPEED_TIME_CONSTANT_S).exp(),
                };
                self.decays = Some(d);
                d
            }
        }
    }

    /// One substep of length `h_s` > 0. The servo moves by its exact
    /// first-order response over `h_s` (stable for any step), then the slew
    /// limit and the hard stop cut that move.
    fn substep(&mut self, target_rad: f64, speed_cmd_m_s: f64, h_s: f64) {
        let SubstepDecays {
            servo: decay,
            speed_gain,
            ..
        } = self.decays_for(h_s);
        let p = &self.params;
        let x = self.state.x_a_rad;
        let max_move = p.rate_limit_rad_s * h_s;
        let dx = ((target_rad - x) * (1.0 - decay)).clamp(-max_move, max_move);
        let x_new = (x + dx).clamp(-p.limit_rad, p.limit_rad);
        let speed = self.state.speed_m_s;
        self.state = SteeringState {
            x_a_rad: x_new,
            v_a_rad_s: (x_new - x) / h_s,
            speed_m_s: speed + (speed_cmd_m_s - speed) * speed_gain,
        };
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may unwrap (workspace rule)
mod tests {
    use super::*;

    fn steering() -> Steering {
        Steering::new(SteeringParams::default()).unwrap()
    }

    #[test]
    fn small_step_is_first_order_whatever_the_dt() {
        // 0.05 rad: initial rate 0.33 rad/s, below the slew limit, so the
        // response is exactly c (1 - e^{-t/τ}) for any substep partition.
        let mut s = steering();
        let dt = 0.0137; // not a multiple of the 1 ms physics step
        let mut t = 0.0;
        for _ in 0..80 {
            let st = s.advance(0.05, 0.2, dt);
            t += dt;
            let exact = 0.05 * (1.0 - (-t / 0.15_f64).exp());
            assert!((st.x_a_rad - exact).abs() < 1e-12, "t={t}");
        }
        // 80 · 13.7 ms > 5 τ: within 1 % of the command.
        assert!(t > 5.0 * 0.15);
        assert!((s.state().x_a_rad - 0.05).abs() < 0.01 * 0.05);
    }

    #[test]
    fn one_long_advance_equals_many_short_ones() {
        let mut a = steering();
        let mut b = steering();
        a.advance(0.25, 0.2, 0.2037);
        for _ in 0..203 {
            b.advance(0.25, 0.2, 1e-3);
        }
        b.advance(0.25, 0.2, 0.2037 - 0.203);
        let (sa, sb) = (a.state(), b.state());
        assert!((sa.x_a_rad - sb.x_a_rad).abs() < 1e-12);
        assert!((sa.speed_m_s - sb.speed_m_s).abs() < 1e-12);
        // The short last substep really is shorter: 204 full steps differ.
        let mut c = steering();
        c.advance(0.25, 0.2, 0.204);
        assert!(c.state().x_a_rad - sa.x_a_rad > 1e-4);
    }

    #[test]
    fn large_step_reaches_command_within_five_tau() {
        let mut s = steering();
        s.advance(0.25, 0.2, 5.0 * 0.15);
        let x = s.state().x_a_rad;
        assert!((x - 0.25).abs() < 0.02 * 0.25, "x = {x}");
        s.advance(0.25, 0.2, 1.0);
        assert!((s.state().x_a_rad - 0.25).abs() < 1e-4);
    }

    #[test]
    fn never_exceeds_limit_or_rate() {
        let mut s = steering();
        let dt = 0.0031;
        let mut prev = s.state().x_a_rad;
        let mut max_abs: f64 = 0.0;
        for i in 0..2400 {
            let cmd = if (i / 600) % 2 == 0 { 10.0 } else { -10.0 };
            let st = s.advance(cmd, 0.2, dt);
            assert!(st.x_a_rad.abs() <= 0.3, "x = {}", st.x_a_rad);
            assert!(((st.x_a_rad - prev) / dt).abs() <= 0.6 + 1e-9);
            assert!(st.v_a_rad_s.abs() <= 0.6 + 1e-9);
            max_abs = max_abs.max(st.x_a_rad.abs());
            prev = st.x_a_rad;
        }
        // It does get to the stop, so the bound above was exercised.
        assert!(max_abs > 0.299);
    }

    #[test]
    fn speed_follows_with_a_lag() {
        let mut s = steering();
        let st = s.advance(0.0, 0.2, SPEED_TIME_CONSTANT_S);
        let expected = 0.2 * (1.0 - (-1.0_f64).exp());
        assert!((st.speed_m_s - expected).abs() < 1e-12);
        let st = s.advance(0.0, f64::NAN, 10.0);
        assert!(st.speed_m_s.abs() < 1e-6, "non-finite speed command stops");
    }

    #[test]
    fn non_finite_command_holds_angle() {
        let mut s = steering();
        s.advance(0.1, 0.2, 0.5);
        let x = s.state().x_a_rad;
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let st = s.advance(bad, 0.2, 0.1);
            assert_eq!(st.x_a_rad, x);
            assert_eq!(st.v_a_rad_s, 0.0);
        }
        let before = s.state();
        assert_eq!(s.advance(0.3, 0.2, f64::NAN), before);
        assert_eq!(s.advance(0.3, 0.2, -1.0), before);
    }

    #[test]
    fn huge_dt_is_bounded_and_finite() {
        let mut s = steering();
        let st = s.advance(0.2, 0.2, 1e6);
        assert!((st.x_a_rad - 0.2).abs() < 1e-9);
        assert!(st.v_a_rad_s.is_finite());
    }

    #[test]
    fn zero_time_constant_is_pure_slew() {
        let mut s = Steering::new(SteeringParams {
            time_constant_s: 0.0,
            ..SteeringParams::default()
        })
        .unwrap();
        let st = s.advance(0.25, 0.2, 0.1);
        assert!((st.x_a_rad - 0.06).abs() < 1e-12);
    }

    #[test]
    fn rejects_bad_params() {
        let e = Steering::new(SteeringParams {
            physics_step_s: 0.0,
            ..SteeringParams::default()
        })
        .unwrap_err();
        assert!(e.to_string().contains("steering.physics_step_s"), "{e}");
    }
}
