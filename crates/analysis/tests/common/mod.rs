//! Parameter sets shared by the integration tests.
#![allow(dead_code)]

use analysis::PdParams;

pub const fn params(m: f64, b: f64, kp: f64, kd: f64) -> PdParams {
    PdParams {
        mass_kg: m,
        damping_n_s_m: b,
        kp_n_m: kp,
        kd_n_s_m: kd,
    }
}

/// The sets of the brief: each has a finite critical delay.
pub const SETS: [PdParams; 4] = [
    params(1.0, 0.5, 20.0, 2.0),
    params(0.5, 1.0, 50.0, 1.0),
    params(2.0, 0.1, 10.0, 5.0),
    params(1.0, 2.0, 100.0, 0.0), // Kd = 0
];

/// b (b + 2 Kd) = 140 >= 2 m Kp = 40: delay-independently stable.
pub const DELAY_INDEPENDENT: PdParams = params(1.0, 10.0, 20.0, 2.0);
