//! The desired human trajectory x_hd(t).

use crate::error::{PlantError, non_negative, positive};

/// Shape of the reference. The paper says "sawtooth" for a left-right swerve
/// between ±0.25 rad with a 10 s period.
#[derive(Debug, Clone, PartialEq, Default)]
pub enum Waveform {
    /// Symmetric ramp up, ramp down (continuous; what a swerve looks like).
    ///
    /// The default: the paper's "sawtooth which varied between 0.25 and −0.25
    /// radians" describes a left-right swerve, and a true sawtooth would
    /// demand an instantaneous full-lock reversal every period, which neither
    /// a driver nor a rate-limited steering servo can do.
    #[default]
    Triangle,
    /// Ramp up then an instant jump back (discontinuous).
    Sawtooth,
    Sine,
    /// +amplitude for the first half period, -amplitude for the second.
    Step,
    /// Piecewise-linear samples (t_s, x_rad), strictly increasing in t, held
    /// at the last value after the end.
    Trace(Vec<(f64, f64)>),
}

#[derive(Debug, Clone, PartialEq)]
pub struct ReferenceParams {
    pub waveform: Waveform,
    /// Peak amplitude. Paper: 0.25 rad.
    pub amplitude_rad: f64,
    /// Period. Paper: 10 s.
    pub period_s: f64,
}

impl Default for ReferenceParams {
    fn default() -> Self {
        Self {
            waveform: Waveform::Triangle,
            amplitude_rad: 0.25,
            period_s: 10.0,
        }
    }
}

/// A validated reference. `at` and `rate` are pure functions of time and
/// never allocate, so the same instance serves the simulator and the loops.
#[derive(Debug, Clone, PartialEq)]
pub struct Reference {
    params: ReferenceParams,
}

impl Reference {
    /// Validates the parameters. Amplitude and period are checked even for a
    /// trace (which ignores them) so a config never carries a silently bad key.
    pub fn new(params: ReferenceParams) -> Result<Self, PlantError> {
        non_negative("reference.amplitude_rad", params.amplitude_rad)?;
        positive("reference.period_s", params.period_s)?;
        if let Waveform::Trace(samples) = &params.waveform {
            validate_trace(samples)?;
        }
        Ok(Self { params })
    }

    pub fn params(&self) -> &ReferenceParams {
        &self.params
    }

    /// x_hd at time `t_s` (rad). Periodic waveforms extend to negative time;
    /// a non-finite time yields 0 rather than NaN.
    pub fn at(&self, t_s: f64) -> f64 {
        if !t_s.is_finite() {
            return 0.0;
        }
        let a = self.params.amplitude_rad;
        match &self.params.waveform {
            Waveform::Triangle => self.triangle(self.phase(t_s)).0,
            // Shifted half a period so x(0) = 0 mid-ramp; the jump from +A to
            // -A falls at T/2, 3T/2, ...
            Waveform::Sawtooth => a * (2.0 * self.phase(t_s + 0.5 * self.params.period_s) - 1.0),
            Waveform::Sine => a * (core::f64::consts::TAU * t_s / self.params.period_s).sin(),
            Waveform::Step => {
                if self.phase(t_s) < 0.5 {
                    a
                } else {
                    -a
                }
            }
            Waveform::Trace(samples) => trace_at(samples, t_s),
        }
    }

    /// dx_hd/dt at `t_s` (rad/s): analytic where defined; 0 on the flat parts
    /// of a step, the segment slope for a trace, and the ramp slope across a
    /// sawtooth jump (the jump itself has no finite derivative).
    pub fn rate(&self, t_s: f64) -> f64 {
        if !t_s.is_finite() {
            return 0.0;
        }
        let a = self.params.amplitude_rad;
        let period = self.params.period_s;
        match &self.params.waveform {
            Waveform::Triangle => self.triangle(self.phase(t_s)).1,
            Waveform::Sawtooth => 2.0 * a / period,
            Waveform::Sine => {
                let w = core::f64::consts::TAU / period;
                a * w * (w * t_s).cos()
            }
            Waveform::Step => 0.0,
            Waveform::Trace(samples) => trace_rate(samples, t_s),
        }
    }

    /// `(self.at(t_s), self.rate(t_s))`, bit for bit, computing the
    /// triangle's phase once (the master asks for both every step).
    #[inline]
    pub fn at_and_rate(&self, t_s: f64) -> (f64, f64) {
        match &self.params.waveform {
            Waveform::Triangle if t_s.is_finite() => self.triangle(self.phase(t_s)),
            _ => (self.at(t_s), self.rate(t_s)),
        }
    }

    /// The triangle's value and slope at phase `p` in [0, 1): up a quarter,
    /// down half a period, up the last quarter.
    #[inline]
    fn triangle(&self, p: f64) -> (f64, f64) {
        let a = self.params.amplitude_rad;
        let slope = 4.0 * a / self.params.period_s;
        if p < 0.25 {
            (4.0 * a * p, slope)
        } else if p < 0.75 {
            (a * (2.0 - 4.0 * p), -slope)
        } else {
            (a * (4.0 * p - 4.0), slope)
        }
    }

    /// Fraction of the period elapsed, in [0, 1).
    fn phase(&self, t_s: f64) -> f64 {
        let q = t_s / self.params.period_s;
        // q - floor(q) is rem_euclid(q, 1) (the fraction is exact), without
        // the software fmod that cost as much as the master's plant step.
        let p = if q.abs() < 4.5e15 {
            let int = q as i64 as f64; // truncation, exact at this size
            let floor = if int > q { int - 1.0 } else { int };
            q - floor
        } else {
            q.rem_euclid(1.0)
        };
        // A tiny negative q rounds up to exactly 1.0.
        if p >= 1.0 { 0.0 } else { p }
    }
}

fn validate_trace(samples: &[(f64, f64)]) -> Result<(), PlantError> {
    if samples.is_empty() {
        return Err(PlantError::InvalidTrace {
            index: 0,
            reason: "trace is empty",
        });
    }
    for (index, &(t, x)) in samples.iter().enumerate() {
        if !t.is_finite() || !x.is_finite() {
            return Err(PlantError::InvalidTrace {
                index,
                reason: "time and angle must be finite",
            });
        }
        if index > 0 && t <= samples[index - 1].0 {
            return Err(PlantError::InvalidTrace {
                index,
                reason: "time must be strictly increasing",
            });
        }
    }
    Ok(())
}

/// Index `i` of the segment [samples[i], samples[i + 1]] containing `t_s`,
/// or None when `t_s` is outside the trace (held at the ends).
fn segment(samples: &[(f64, f64)], t_s: f64) -> Option<usize> {
    let (first, last) = (samples.first()?.0, samples.last()?.0);
    if t_s < first || t_s >= last {
        return None;
    }
    // Number of samples with t <= t_s is >= 1 here and < len.
    Some(samples.partition_point(|&(t, _)| t <= t_s) - 1)
}

fn trace_at(samples: &[(f64, f64)], t_s: f64) -> f64 {
    match segment(samples, t_s) {
        Some(i) => {
            let ((t0, x0), (t1, x1)) = (samples[i], samples[i + 1]);
            x0 + (x1 - x0) * (t_s - t0) / (t1 - t0)
        }
        None => match samples.first() {
            Some(&(t0, x0)) if t_s < t0 => x0,
            _ => samples.last().map_or(0.0, |&(_, x)| x),
        },
    }
}

fn trace_rate(samples: &[(f64, f64)], t_s: f64) -> f64 {
    segment(samples, t_s).map_or(0.0, |i| {
        let ((t0, x0), (t1, x1)) = (samples[i], samples[i + 1]);
        (x1 - x0) / (t1 - t0)
    })
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may unwrap (workspace rule)
mod tests {
    use super::*;

    const A: f64 = 0.25;
    const T: f64 = 10.0;

    #[test]
    fn at_and_rate_is_at_then_rate_bit_for_bit() {
        let shapes = [
            Waveform::Triangle,
            Waveform::Sawtooth,
            Waveform::Sine,
            Waveform::Step,
            Waveform::Trace(vec![(0.0, 0.0), (1.0, 0.2), (3.0, -0.1)]),
        ];
        let mut rng = seeded::Rng::new(5);
        for waveform in shapes {
            let r = Reference::new(ReferenceParams {
                waveform,
                amplitude_rad: 0.25,
                period_s: 10.0,
            })
            .unwrap();
            let edges = [0.0, 2.5, 7.5, 10.0, -2.5, f64::NAN, f64::INFINITY];
            let draws = (0..20_000).map(|_| rng.uniform_in(-30.0, 50.0));
            for t in edges.into_iter().chain(draws) {
                let (x, v) = r.at_and_rate(t);
                assert_eq!(x.to_bits(), r.at(t).to_bits(), "at {t}");
                assert_eq!(v.to_bits(), r.rate(t).to_bits(), "rate {t}");
            }
        }
    }

    #[test]
    fn phase_is_rem_euclid() {
        let r = reference(Waveform::Triangle);
        let mut t = -25.0;
        while t < 60.0 {
            let want = (t / T).rem_euclid(1.0);
            let want = if want >= 1.0 { 0.0 } else { want };
            // Bit for bit (a whole negative period may give +0 for -0).
            assert!(
                r.phase(t).to_bits() == want.to_bits() || (want == 0.0 && r.phase(t) == 0.0),
                "{t}"
            );
            t += 0.000_7;
        }
        for t in [0.0, 10.0, 1e17, -1e-300, 40.0] {
            let want = (t / T).rem_euclid(1.0);
            let want = if want >= 1.0 { 0.0 } else { want };
            assert_eq!(r.phase(t), want, "{t}");
        }
    }

    fn reference(waveform: Waveform) -> Reference {
        Reference::new(ReferenceParams {
            waveform,
            amplitude_rad: A,
            period_s: T,
        })
        .unwrap()
    }

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() < 1e-12
    }

    #[test]
    fn default_is_the_papers_swerve() {
        let p = ReferenceParams::default();
        assert_eq!(p.waveform, Waveform::Triangle);
        assert_eq!((p.amplitude_rad, p.period_s), (0.25, 10.0));
        assert!(Reference::new(p).is_ok());
    }

    #[test]
    fn triangle_key_points() {
        let r = reference(Waveform::Triangle);
        for k in [0.0, 1.0, 3.0, -2.0] {
            let t0 = k * T;
            assert!(close(r.at(t0), 0.0));
            assert!(close(r.at(t0 + T / 4.0), A));
            assert!(close(r.at(t0 + T / 2.0), 0.0));
            assert!(close(r.at(t0 + 3.0 * T / 4.0), -A));
            assert!(close(r.at(t0 + T / 8.0), A / 2.0));
        }
        assert!(close(r.rate(1.0), 4.0 * A / T));
        assert!(close(r.rate(5.0), -4.0 * A / T));
        assert!(close(r.rate(9.0), 4.0 * A / T));
        let peak = (0..10_000)
            .map(|i| r.at(i as f64 * 1e-3).abs())
            .fold(0.0, f64::max);
        assert!(close(peak, A));
    }

    #[test]
    fn sawtooth_key_points() {
        let r = reference(Waveform::Sawtooth);
        assert!(close(r.at(0.0), 0.0));
        assert!(close(r.at(T / 4.0), A / 2.0));
        // Just before and at the jump at T/2.
        assert!((r.at(T / 2.0 - 1e-9) - A).abs() < 1e-9);
        assert!(close(r.at(T / 2.0), -A));
        assert!(close(r.at(3.0 * T / 4.0), -A / 2.0));
        assert!(close(r.at(T), 0.0));
        assert!(close(r.at(2.3 + 4.0 * T), r.at(2.3)));
        assert!(close(r.rate(7.0), 2.0 * A / T));
    }

    #[test]
    fn sine_key_points() {
        let r = reference(Waveform::Sine);
        assert!(close(r.at(0.0), 0.0));
        assert!(close(r.at(T / 4.0), A));
        assert!(r.at(T / 2.0).abs() < 1e-12);
        assert!(close(r.at(3.0 * T / 4.0), -A));
        assert!((r.at(1.7 + 3.0 * T) - r.at(1.7)).abs() < 1e-12);
        let w = core::f64::consts::TAU / T;
        assert!(close(r.rate(0.0), A * w));
        assert!(r.rate(T / 4.0).abs() < 1e-12);
    }

    #[test]
    fn step_key_points() {
        let r = reference(Waveform::Step);
        assert_eq!(r.at(0.0), A);
        assert_eq!(r.at(T / 4.0), A);
        assert_eq!(r.at(T / 2.0), -A);
        assert_eq!(r.at(3.0 * T / 4.0), -A);
        assert_eq!(r.at(T), A);
        assert_eq!(r.at(-0.1), -A);
        assert_eq!(r.rate(1.0), 0.0);
    }

    #[test]
    fn rate_matches_finite_difference() {
        for w in [Waveform::Triangle, Waveform::Sawtooth, Waveform::Sine] {
            let r = reference(w);
            for t in [0.3, 1.9, 4.1, 6.6, 8.8] {
                let h = 1e-6;
                let fd = (r.at(t + h) - r.at(t - h)) / (2.0 * h);
                assert!((fd - r.rate(t)).abs() < 1e-6, "t={t}");
            }
        }
    }

    #[test]
    fn trace_interpolates_and_holds() {
        let r = reference(Waveform::Trace(vec![(1.0, 0.0), (2.0, 0.2), (4.0, -0.2)]));
        assert_eq!(r.at(0.0), 0.0); // held before the start
        assert!(close(r.at(1.5), 0.1));
        assert!(close(r.at(2.0), 0.2));
        assert!(close(r.at(3.0), 0.0));
        assert!(close(r.at(3.5), -0.1));
        assert_eq!(r.at(4.0), -0.2);
        assert_eq!(r.at(100.0), -0.2); // held after the end
        assert!(close(r.rate(1.5), 0.2));
        assert!(close(r.rate(2.5), -0.2));
        assert_eq!(r.rate(0.5), 0.0);
        assert_eq!(r.rate(5.0), 0.0);
        let single = reference(Waveform::Trace(vec![(0.0, 0.1)]));
        assert_eq!(
            (single.at(-1.0), single.at(0.0), single.at(9.0)),
            (0.1, 0.1, 0.1)
        );
        assert_eq!(single.rate(0.0), 0.0);
    }

    #[test]
    fn rejects_bad_params() {
        let bad = |waveform, amplitude_rad, period_s| {
            Reference::new(ReferenceParams {
                waveform,
                amplitude_rad,
                period_s,
            })
            .unwrap_err()
        };
        let e = bad(Waveform::Sine, 0.25, 0.0);
        assert!(e.to_string().contains("reference.period_s"), "{e}");
        let e = bad(Waveform::Sine, -0.1, 10.0);
        assert!(e.to_string().contains("reference.amplitude_rad"), "{e}");
        assert!(matches!(
            bad(Waveform::Sine, f64::NAN, 10.0),
            PlantError::InvalidParam { .. }
        ));
        assert_eq!(
            bad(Waveform::Trace(vec![]), A, T),
            PlantError::InvalidTrace {
                index: 0,
                reason: "trace is empty"
            }
        );
        assert!(matches!(
            bad(
                Waveform::Trace(vec![(0.0, 0.0), (1.0, 0.1), (1.0, 0.2)]),
                A,
                T
            ),
            PlantError::InvalidTrace { index: 2, .. }
        ));
        assert!(matches!(
            bad(Waveform::Trace(vec![(0.0, 0.0), (1.0, f64::NAN)]), A, T),
            PlantError::InvalidTrace { index: 1, .. }
        ));
    }

    #[test]
    fn non_finite_time_is_zero() {
        for w in [
            Waveform::Triangle,
            Waveform::Sawtooth,
            Waveform::Sine,
            Waveform::Step,
        ] {
            let r = reference(w);
            assert_eq!(r.at(f64::NAN), 0.0);
            assert_eq!(r.rate(f64::INFINITY), 0.0);
        }
    }
}
