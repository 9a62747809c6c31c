//! Road force at the front-left tie rod, as the TS-250 load cell reads it.

use crate::error::{PlantError, non_negative, or_zero, positive};
use crate::steering::SteeringState;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RoadParams {
    /// Tie-rod force per rad of steering angle (lbf/rad).
    pub stiffness_lbf_rad: f64,
    /// Tie-rod force per rad/s of steering rate (lbf s/rad).
    pub damping_lbf_s_rad: f64,
    /// Load-cell noise standard deviation (lbf).
    pub noise_lbf: f64,
    /// Load-cell range; readings saturate here. TS-250: 250 lbf.
    pub range_lbf: f64,
}

impl Default for RoadParams {
    /// Only the range is in the paper. 300 lbf/rad puts the swerve peak
    /// (0.25 rad) at 75 lbf and full lock at 90 lbf: well inside the 250 lbf
    /// cell, a soft road that the 1/270 force gain turns into a fraction of a
    /// newton metre at the wheel. 60 lbf s/rad (a 0.2 s ratio to stiffness)
    /// damps the tire scrub so the servo's fast moves are felt, not rung.
    /// 0.5 lbf noise is 0.2 % of the cell's span, typical of a strain-gauge
    /// cell through an amplifier and DAQ.
    fn default() -> Self {
        Self {
            stiffness_lbf_rad: 300.0,
            damping_lbf_s_rad: 60.0,
            noise_lbf: 0.5,
            range_lbf: 250.0,
        }
    }
}

/// Stream label for `seeded::Rng::derive`, so load-cell noise never shares
/// draws with anything else seeded from the same run seed.
pub const LOAD_CELL_STREAM: u64 = 0x4c4f_4144_4345_4c4c; // "LOADCELL"

/// F = stiffness·x_a + damping·v_a + noise, saturated at ±range (lbf).
///
/// Positive force resists positive steering. The force does not depend on
/// forward speed: a steered tire resists at standstill too (more, if
/// anything), and the paper's runs hold 0.2 m/s, so a speed factor would add
/// a parameter without changing any experiment we reproduce.
#[derive(Debug, Clone, PartialEq)]
pub struct LoadCell {
    params: RoadParams,
    rng: seeded::Rng,
}

impl LoadCell {
    /// Noise is drawn from `Rng::derive(seed, LOAD_CELL_STREAM)`: the same
    /// seed gives the same readings, bit for bit.
    pub fn new(params: RoadParams, seed: u64) -> Result<Self, PlantError> {
        non_negative("road.stiffness_lbf_rad", params.stiffness_lbf_rad)?;
        non_negative("road.damping_lbf_s_rad", params.damping_lbf_s_rad)?;
        non_negative("road.noise_lbf", params.noise_lbf)?;
        positive("road.range_lbf", params.range_lbf)?;
        Ok(Self {
            params,
            rng: seeded::Rng::derive(seed, LOAD_CELL_STREAM),
        })
    }

    pub fn params(&self) -> &RoadParams {
        &self.params
    }

    /// One reading (lbf). Draws one noise sample per call whatever the noise
    /// level, so the stream position depends only on the number of reads.
    /// Non-finite state components count as 0.
    pub fn read(&mut self, s: &SteeringState) -> f64 {
        let p = &self.params;
        let noise_lbf = self.rng.normal(0.0, p.noise_lbf);
        let f_lbf = p.stiffness_lbf_rad * or_zero(s.x_a_rad)
            + p.damping_lbf_s_rad * or_zero(s.v_a_rad_s)
            + noise_lbf;
        // inf saturates in the clamp; only NaN (inf - inf) needs a fallback.
        if f_lbf.is_nan() {
            0.0
        } else {
            f_lbf.clamp(-p.range_lbf, p.range_lbf)
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may unwrap (workspace rule)
mod tests {
    use super::*;

    fn quiet() -> RoadParams {
        RoadParams {
            noise_lbf: 0.0,
            ..RoadParams::default()
        }
    }

    fn state(x_a_rad: f64, v_a_rad_s: f64) -> SteeringState {
        SteeringState {
            x_a_rad,
            v_a_rad_s,
            speed_m_s: 0.2,
        }
    }

    #[test]
    fn zero_noise_reading_is_the_linear_formula() {
        let mut c = LoadCell::new(quiet(), 1).unwrap();
        assert!((c.read(&state(0.25, 0.0)) - 75.0).abs() < 1e-12);
        assert!((c.read(&state(0.1, -0.5)) - 0.0).abs() < 1e-12);
        assert!((c.read(&state(-0.2, -0.1)) + 66.0).abs() < 1e-12);
    }

    #[test]
    fn saturates_at_range() {
        let mut c = LoadCell::new(RoadParams::default(), 3).unwrap();
        assert_eq!(c.read(&state(0.3, 10.0)), 250.0);
        assert_eq!(c.read(&state(-0.3, -10.0)), -250.0);
        assert_eq!(c.read(&state(f64::MAX, f64::MAX)), 250.0);
    }

    #[test]
    fn noise_is_deterministic_from_seed() {
        let read_n = |seed| {
            let mut c = LoadCell::new(RoadParams::default(), seed).unwrap();
            (0..100)
                .map(|_| c.read(&state(0.1, 0.0)))
                .collect::<Vec<_>>()
        };
        let a = read_n(42);
        assert_eq!(a, read_n(42));
        assert_ne!(a, read_n(43));
        // Noise is around the formula with about the configured spread.
        let mean = a.iter().sum::<f64>() / a.len() as f64;
        let sd = (a.iter().map(|f| (f - mean).powi(2)).sum::<f64>() / a.len() as f64).sqrt();
        assert!((mean - 30.0).abs() < 0.3, "mean {mean}");
        assert!(sd > 0.3 && sd < 0.7, "sd {sd}");
    }

    #[test]
    fn non_finite_state_never_nan() {
        let mut c = LoadCell::new(quiet(), 0).unwrap();
        assert_eq!(c.read(&state(f64::NAN, f64::INFINITY)), 0.0);
        assert!((c.read(&state(0.1, f64::NAN)) - 30.0).abs() < 1e-12);
        let mut c = LoadCell::new(RoadParams::default(), 0).unwrap();
        // Finite but opposite huge terms overflow to inf - inf.
        let f = c.read(&state(f64::MAX, -f64::MAX));
        assert!(f.is_finite());
    }

    #[test]
    fn rejects_bad_params() {
        let e = LoadCell::new(
            RoadParams {
                range_lbf: 0.0,
                ..RoadParams::default()
            },
            0,
        )
        .unwrap_err();
        assert!(e.to_string().contains("road.range_lbf"), "{e}");
        assert!(
            LoadCell::new(
                RoadParams {
                    noise_lbf: -1.0,
                    ..RoadParams::default()
                },
                0
            )
            .is_err()
        );
    }
}
