//! The translational scenarios' hardware: one mass on a rail, sensed for
//! its position, velocity and the outside force on it where a sensor gives
//! one, and pushed by an actuator force. `two_mass_pd`'s two masses are
//! free ones; `wall_contact`'s master has the human model's hand on it (as
//! the wheel has the operator's), its slave meets the wall. [`SimMass`] is
//! the model they always ran: a semi-implicit Euler step under the held
//! forces and viscous damping, in the same floating-point order.

use config::{TwoMassPdParams, WallContactParams};

/// A mass's sensors at the start of a period.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MassReading {
    pub x_m: f64,
    pub v_m_s: f64,
    /// The outside force on the mass (N, towards +x) where a sensor
    /// measures it: the human's push on a master, the wall's on a slave
    /// (then ≤ 0).
    pub external_n: Option<f64>,
}

impl MassReading {
    /// `reading`, or without one the mass where it was last seen, at rest
    /// and with no outside force known (the side's view in its safe
    /// state); `held_x` follows the last valid reading.
    #[inline]
    pub fn or_held(reading: Option<MassReading>, held_x: &mut f64) -> MassReading {
        let r = reading.unwrap_or(MassReading {
            x_m: *held_x,
            ..MassReading::default()
        });
        *held_x = r.x_m;
        r
    }
}

/// A 1-DOF translational device.
pub trait MassHardware {
    /// The sensors at run time `t_s` (None: no valid reading, the side's
    /// safe state). Takes the time because a simulated hand moves with it.
    fn read(&mut self, t_s: f64) -> Option<MassReading>;
    /// Pushes with `force_n` (N, towards +x) over `dt_s`; returns the force
    /// the actuator applies after its limit (a non-finite one is none).
    fn write(&mut self, force_n: f64, dt_s: f64) -> f64;
}

/// The human's reference in `wall_contact`: a ramp at the approach speed
/// from 0 that stops at the target.
pub fn approach_reference_m(p: &WallContactParams, t_s: f64) -> f64 {
    let travelled = p.human_approach_speed_m_s * t_s.max(0.0);
    if p.human_target_m >= 0.0 {
        travelled.min(p.human_target_m)
    } else {
        (-travelled).max(p.human_target_m)
    }
}

/// What acts on a simulated mass besides its actuator.
#[derive(Debug, Clone, Copy)]
enum Outside {
    Nothing,
    /// `wall_contact`'s human: `k_h (x_ref(t) - x) - b_h v`.
    Hand(WallContactParams),
    /// `wall_contact`'s wall: `-max(0, k_e (x - x_w) + b_e v)` beyond it.
    Wall(WallContactParams),
}

/// The simulated mass.
#[derive(Debug, Clone)]
pub struct SimMass {
    mass_kg: f64,
    damping_n_s_m: f64,
    force_limit_n: f64,
    outside: Outside,
    x: f64,
    v: f64,
    /// The outside force from the last read, held over the period.
    external_n: f64,
}

impl SimMass {
    /// A free mass at `x0`, moving at `v0`, with `two_mass_pd`'s mass,
    /// damping and limit.
    pub fn new(p: &TwoMassPdParams, x0: f64, v0: f64) -> Self {
        Self::with(
            p.mass_kg,
            p.damping_n_s_m,
            p.force_limit_n,
            Outside::Nothing,
            x0,
            v0,
        )
    }

    /// `wall_contact`'s master at rest at 0, the human's hand on it.
    pub fn with_hand(p: &WallContactParams) -> Self {
        Self::with(
            p.master_mass_kg,
            p.master_damping_n_s_m,
            p.force_limit_n,
            Outside::Hand(*p),
            0.0,
            0.0,
        )
    }

    /// `wall_contact`'s slave at rest at 0, before the wall.
    pub fn before_wall(p: &WallContactParams) -> Self {
        Self::with(
            p.slave_mass_kg,
            p.slave_damping_n_s_m,
            p.force_limit_n,
            Outside::Wall(*p),
            0.0,
            0.0,
        )
    }

    /// The same mass placed at `x`, moving at `v`.
    pub fn at(self, x: f64, v: f64) -> Self {
        Self { x, v, ..self }
    }

    fn with(mass_kg: f64, damping: f64, limit: f64, outside: Outside, x: f64, v: f64) -> Self {
        Self {
            mass_kg,
            damping_n_s_m: damping,
            force_limit_n: limit,
            outside,
            x,
            v,
            external_n: 0.0,
        }
    }
}

impl MassHardware for SimMass {
    #[inline]
    fn read(&mut self, t_s: f64) -> Option<MassReading> {
        let (x, v) = (self.x, self.v);
        let external = match &self.outside {
            Outside::Nothing => None,
            Outside::Hand(p) => Some(
                p.human_stiffness_n_m * (approach_reference_m(p, t_s) - x)
                    - p.human_damping_n_s_m * v,
            ),
            Outside::Wall(p) => {
                let depth = x - p.wall_position_m;
                let push = if depth > 0.0 {
                    (p.wall_stiffness_n_m * depth + p.wall_damping_n_s_m * v).max(0.0)
                } else {
                    0.0
                };
                Some(-push)
            }
        };
        self.external_n = external.unwrap_or(0.0);
        Some(MassReading {
            x_m: x,
            v_m_s: v,
            external_n: external,
        })
    }

    #[inline]
    fn write(&mut self, force_n: f64, dt_s: f64) -> f64 {
        // A non-finite force (a diverged state) never reaches the mass.
        let f_applied = plant::limited(force_n, self.force_limit_n);
        let (x, v) = (self.x, self.v);
        // The sums in the order the scenarios always computed them.
        let net = match self.outside {
            Outside::Nothing => f_applied - self.damping_n_s_m * v,
            Outside::Hand(_) => self.external_n + f_applied - self.damping_n_s_m * v,
            Outside::Wall(_) => f_applied + self.external_n - self.damping_n_s_m * v,
        };
        let v_next = v + dt_s * net / self.mass_kg;
        let x_next = x + dt_s * v_next;
        if v_next.is_finite() && x_next.is_finite() {
            self.v = v_next;
            self.x = x_next;
        }
        f_applied
    }
}
