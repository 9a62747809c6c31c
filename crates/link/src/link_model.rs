//! [`LinkModel`]: per-sample loss and delay decisions.
//!
//! Determinism contract: the decisions depend only on the parameters, the
//! seed, the stream and the *order* of `on_send` calls (the k-th call gets the
//! k-th decision); `t_send_ns` only offsets the arrival time. Each call
//! consumes a fixed number of draws from two independent generators, one for
//! loss and one for delay, so the delay of packet k does not depend on whether
//! earlier packets were lost, nor on the loss model at all.

use seeded::{NORMAL_BATCH, Rng};

use crate::error::LinkError;
use crate::model::{DelayModel, LinkParams, LossModel, Verdict};

/// The seeded loss/delay decision maker for one link direction.
#[derive(Debug, Clone)]
pub struct LinkModel {
    delay: DelayModel,
    loss: LossModel,
    loss_rng: Rng,
    delay_rng: Rng,
    /// Gilbert-Elliott channel state (starts Good).
    ge_bad: bool,
    /// Previous delay, for the AR(1) blend; `None` before the first sample so
    /// the first delay is an unbiased draw rather than a blend with zero.
    prev_delay_s: Option<f64>,
    /// Next trace index.
    trace_idx: usize,
    /// Standard normals drawn ahead from `delay_rng` in one batch (the same
    /// values, in the same order, as one draw per call: see
    /// `Rng::standard_normals`), and how many of them are used.
    normals: [f64; NORMAL_BATCH],
    normals_used: usize,
}

impl LinkModel {
    /// Validates `params` and seeds both generators from `(seed, stream)`.
    /// Clones the delay trace here, so `on_send` never allocates.
    pub fn new(params: &LinkParams, seed: u64, stream: u64) -> Result<Self, LinkError> {
        params.validate()?;
        let mut base = Rng::derive(seed, stream);
        let loss_rng = Rng::new(base.next_u64());
        let delay_rng = Rng::new(base.next_u64());
        Ok(Self {
            delay: params.delay.clone(),
            loss: params.loss,
            loss_rng,
            delay_rng,
            ge_bad: false,
            prev_delay_s: None,
            trace_idx: 0,
            normals: [0.0; NORMAL_BATCH],
            normals_used: NORMAL_BATCH,
        })
    }

    /// Decides the fate of one sent sample. `seq` is not used in the decision
    /// (see the module docs: the call order is what counts); it is accepted so
    /// callers pass what they have and the signature can carry it later.
    #[inline]
    pub fn on_send(&mut self, seq: u64, t_send_ns: u64) -> Verdict {
        let _ = seq;
        // Both draws always happen, in this order, whatever the outcome.
        let lost = self.draw_loss();
        let delay_s = self.draw_delay_s();
        if lost {
            return Verdict::Lost;
        }
        let requested_delay_ns = crate::secs_to_ns(delay_s);
        Verdict::Deliver {
            at_ns: t_send_ns.saturating_add(requested_delay_ns),
            requested_delay_ns,
        }
    }

    /// Whether the Gilbert-Elliott chain is in its Bad state (always false for
    /// the other loss models). Exposed for telemetry.
    pub fn in_bad_state(&self) -> bool {
        self.ge_bad
    }

    /// None: 0 draws; Bernoulli: 1; Gilbert-Elliott: 2 (loss in the current
    /// state, then the state transition).
    fn draw_loss(&mut self) -> bool {
        match self.loss {
            LossModel::None => false,
            LossModel::Bernoulli { p } => self.loss_rng.bernoulli(p),
            LossModel::GilbertElliott {
                p_good_to_bad,
                p_bad_to_good,
                loss_good,
                loss_bad,
            } => {
                let p_loss = if self.ge_bad { loss_bad } else { loss_good };
                let lost = self.loss_rng.bernoulli(p_loss);
                let p_switch = if self.ge_bad {
                    p_bad_to_good
                } else {
                    p_good_to_bad
                };
                if self.loss_rng.bernoulli(p_switch) {
                    self.ge_bad = !self.ge_bad;
                }
                lost
            }
        }
    }

    /// Constant and Trace: 0 draws; Uniform: 1; Normal: 2 (Box-Muller, taken
    /// from the batch drawn ahead).
    fn draw_delay_s(&mut self) -> f64 {
        match &self.delay {
            DelayModel::Constant { delay_s } => *delay_s,
            DelayModel::Uniform {
                min_s,
                max_s,
                correlation,
            } => {
                let x = self.delay_rng.uniform_in(*min_s, *max_s);
                let rho = *correlation;
                self.blend(x, rho)
            }
            DelayModel::Normal {
                mean_s,
                std_s,
                min_s,
                correlation,
            } => {
                // Censored at min_s (a draw below becomes min_s) rather than
                // rejection-sampled, to keep a fixed draw count per call. The
                // AR(1) blend of values >= min_s stays >= min_s.
                if self.normals_used == NORMAL_BATCH {
                    self.normals = self.delay_rng.standard_normals();
                    self.normals_used = 0;
                }
                let z = self.normals[self.normals_used % NORMAL_BATCH];
                self.normals_used += 1;
                // As Rng::normal: mean + std * z.
                let x = (*mean_s + *std_s * z).max(*min_s);
                let rho = *correlation;
                self.blend(x, rho)
            }
            DelayModel::Trace { delays_s, repeat } => {
                // Validation guarantees a non-empty trace; `get` keeps this
                // panic-free regardless.
                let d = delays_s.get(self.trace_idx).copied().unwrap_or(0.0);
                let last = delays_s.len().saturating_sub(1);
                self.trace_idx = if self.trace_idx >= last {
                    if *repeat { 0 } else { last }
                } else {
                    self.trace_idx + 1
                };
                d
            }
        }
    }

    /// AR(1): d_k = rho d_{k-1} + (1 - rho) x_k.
    fn blend(&mut self, x_s: f64, rho: f64) -> f64 {
        let d = match self.prev_delay_s {
            Some(prev) => rho * prev + (1.0 - rho) * x_s,
            None => x_s,
        };
        self.prev_delay_s = Some(d);
        d
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::ReorderPolicy;

    fn params(delay: DelayModel, loss: LossModel) -> LinkParams {
        LinkParams {
            delay,
            loss,
            relay_period_s: None,
            reorder: ReorderPolicy::DeliverAll,
            capacity: 16,
        }
    }

    fn uniform(rho: f64) -> DelayModel {
        DelayModel::Uniform {
            min_s: 0.05,
            max_s: 0.25,
            correlation: rho,
        }
    }

    /// Delays in seconds of `n` sends (panics on a loss: use LossModel::None).
    fn delays_s(p: &LinkParams, seed: u64, n: usize) -> Vec<f64> {
        let mut m = LinkModel::new(p, seed, 0).unwrap();
        (0..n as u64)
            .map(|k| match m.on_send(k, k * 1_000_000) {
                Verdict::Deliver {
                    at_ns,
                    requested_delay_ns,
                } => {
                    assert_eq!(at_ns, k * 1_000_000 + requested_delay_ns);
                    requested_delay_ns as f64 * 1e-9
                }
                Verdict::Lost => panic!("unexpected loss"),
            })
            .collect()
    }

    fn mean_std(x: &[f64]) -> (f64, f64) {
        let n = x.len() as f64;
        let mean = x.iter().sum::<f64>() / n;
        let var = x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n;
        (mean, var.sqrt())
    }

    fn lag1_autocorr(x: &[f64]) -> f64 {
        let (mean, std) = mean_std(x);
        let cov = x
            .windows(2)
            .map(|w| (w[0] - mean) * (w[1] - mean))
            .sum::<f64>()
            / (x.len() - 1) as f64;
        cov / (std * std)
    }

    fn loss_rate(loss: LossModel, seed: u64, n: u64) -> f64 {
        let p = params(DelayModel::Constant { delay_s: 0.0 }, loss);
        let mut m = LinkModel::new(&p, seed, 3).unwrap();
        let lost = (0..n).filter(|&k| m.on_send(k, k) == Verdict::Lost).count();
        lost as f64 / n as f64
    }

    #[test]
    fn new_rejects_invalid_params() {
        let p = params(DelayModel::Constant { delay_s: -1.0 }, LossModel::None);
        assert_eq!(
            LinkModel::new(&p, 1, 0).map(|_| ()).map_err(|e| e.field()),
            Err("delay.delay_s")
        );
    }

    #[test]
    fn deterministic_per_seed_and_stream() {
        let p = params(
            DelayModel::Normal {
                mean_s: 0.1,
                std_s: 0.03,
                min_s: 0.02,
                correlation: 0.3,
            },
            LossModel::Bernoulli { p: 0.2 },
        );
        let run = |seed, stream| {
            let mut m = LinkModel::new(&p, seed, stream).unwrap();
            (0..2000u64)
                .map(|k| m.on_send(k, k * 1_000_000))
                .collect::<Vec<_>>()
        };
        assert_eq!(run(7, 0), run(7, 0));
        assert_ne!(run(7, 0), run(7, 1));
        assert_ne!(run(7, 0), run(8, 0));
    }

    #[test]
    fn delay_stream_does_not_depend_on_loss() {
        // Fixed draws per call: the delay of packet k is the same whatever the
        // loss model and whatever happened to earlier packets.
        let lossless = params(uniform(0.4), LossModel::None);
        let lossy = params(
            uniform(0.4),
            LossModel::GilbertElliott {
                p_good_to_bad: 0.1,
                p_bad_to_good: 0.2,
                loss_good: 0.1,
                loss_bad: 0.8,
            },
        );
        let reference = delays_s(&lossless, 11, 5000);
        let mut m = LinkModel::new(&lossy, 11, 0).unwrap();
        let mut lost = 0;
        for (k, want_s) in reference.iter().enumerate() {
            match m.on_send(k as u64, 0) {
                Verdict::Deliver { at_ns, .. } => {
                    assert_eq!(at_ns as f64 * 1e-9, *want_s, "packet {k}");
                }
                Verdict::Lost => lost += 1,
            }
        }
        assert!(lost > 500, "the lossy model must actually lose ({lost})");
    }

    #[test]
    fn constant_delay_is_exact() {
        let p = params(DelayModel::Constant { delay_s: 0.25 }, LossModel::None);
        let mut m = LinkModel::new(&p, 1, 0).unwrap();
        for t_ns in [0u64, 1, 123_456_789, u64::MAX / 2] {
            assert_eq!(
                m.on_send(0, t_ns),
                Verdict::Deliver {
                    at_ns: t_ns + 250_000_000,
                    requested_delay_ns: 250_000_000
                }
            );
        }
        // Saturates instead of overflowing.
        assert_eq!(
            m.on_send(0, u64::MAX),
            Verdict::Deliver {
                at_ns: u64::MAX,
                requested_delay_ns: 250_000_000
            }
        );
    }

    #[test]
    fn uniform_within_bounds_with_right_mean() {
        let d = delays_s(&params(uniform(0.0), LossModel::None), 5, 100_000);
        assert!(d.iter().all(|&x| (0.05..=0.25).contains(&x)));
        let (mean, std) = mean_std(&d);
        // Standard error of the mean: 0.2/sqrt(12)/sqrt(1e5) ~ 1.8e-4.
        assert!((mean - 0.15).abs() < 1e-3, "mean {mean}");
        assert!((std - 0.2 / 12f64.sqrt()).abs() < 1e-3, "std {std}");
        // Both halves of the range are visited.
        assert!(d.iter().any(|&x| x < 0.06) && d.iter().any(|&x| x > 0.24));
    }

    #[test]
    fn normal_moments_and_floor() {
        let p = params(
            DelayModel::Normal {
                mean_s: 0.2,
                std_s: 0.03,
                min_s: 0.0,
                correlation: 0.0,
            },
            LossModel::None,
        );
        let d = delays_s(&p, 9, 100_000);
        let (mean, std) = mean_std(&d);
        assert!((mean - 0.2).abs() < 1e-3, "mean {mean}");
        assert!((std - 0.03).abs() < 1e-3, "std {std}");

        // A floor inside the bulk: draws below it are censored to it, so the
        // mass at the floor is P(N < min) = Phi(-0.4) ~ 0.3446.
        let floored = |rho: f64| {
            let p = params(
                DelayModel::Normal {
                    mean_s: 0.1,
                    std_s: 0.05,
                    min_s: 0.08,
                    correlation: rho,
                },
                LossModel::None,
            );
            delays_s(&p, 9, 100_000)
        };
        let d = floored(0.0);
        assert!(d.iter().all(|&x| x >= 0.08));
        let at_floor = d.iter().filter(|&&x| x == 0.08).count() as f64 / d.len() as f64;
        assert!(
            (at_floor - 0.3446).abs() < 0.005,
            "mass at floor {at_floor}"
        );
        // The AR(1) blend of floored draws never dips below the floor either.
        assert!(floored(0.5).iter().all(|&x| x >= 0.08));
    }

    #[test]
    fn ar1_correlation_raises_lag1_autocorrelation() {
        let white = delays_s(&params(uniform(0.0), LossModel::None), 21, 50_000);
        let red = delays_s(&params(uniform(0.8), LossModel::None), 21, 50_000);
        let (r_white, r_red) = (lag1_autocorr(&white), lag1_autocorr(&red));
        assert!(r_white.abs() < 0.02, "white lag-1 {r_white}");
        // AR(1) with coefficient rho has lag-1 autocorrelation rho.
        assert!((r_red - 0.8).abs() < 0.03, "red lag-1 {r_red}");
        // The blend keeps the mean and stays within the bounds.
        let (mean, _) = mean_std(&red);
        assert!((mean - 0.15).abs() < 2e-3, "mean {mean}");
        assert!(red.iter().all(|&x| (0.05..=0.25).contains(&x)));
    }

    #[test]
    fn bernoulli_loss_rate_within_ci() {
        let n = 100_000;
        for p in [0.0, 0.02, 0.3, 1.0] {
            let rate = loss_rate(LossModel::Bernoulli { p }, 13, n);
            // 99% two-sided CI half-width: 2.576 sqrt(p(1-p)/n).
            let half = 2.576 * (p * (1.0 - p) / n as f64).sqrt();
            assert!((rate - p).abs() <= half, "p {p}: rate {rate} half {half}");
        }
        assert_eq!(loss_rate(LossModel::None, 13, 10_000), 0.0);
    }

    #[test]
    fn gilbert_elliott_long_run_loss_is_stationary_value() {
        let (p_gb, p_bg, l_g, l_b) = (0.01, 0.1, 0.01, 0.5);
        let pi_bad = p_gb / (p_gb + p_bg);
        let expected = pi_bad * l_b + (1.0 - pi_bad) * l_g;
        let rate = loss_rate(
            LossModel::GilbertElliott {
                p_good_to_bad: p_gb,
                p_bad_to_good: p_bg,
                loss_good: l_g,
                loss_bad: l_b,
            },
            17,
            500_000,
        );
        // Bursts inflate the variance ~10x over Bernoulli; sd ~ 1e-3 here.
        assert!((rate - expected).abs() < 4e-3, "rate {rate} vs {expected}");
        // And the losses are bursty: clearly not the Bernoulli rate of Good.
        assert!(rate > 3.0 * l_g);
    }

    #[test]
    fn gilbert_elliott_visits_bad_state() {
        let p = params(
            DelayModel::Constant { delay_s: 0.0 },
            LossModel::GilbertElliott {
                p_good_to_bad: 1.0,
                p_bad_to_good: 1.0,
                loss_good: 0.0,
                loss_bad: 1.0,
            },
        );
        // Deterministic alternation: Good (delivered), Bad (lost), ...
        let mut m = LinkModel::new(&p, 1, 0).unwrap();
        for k in 0..10u64 {
            let v = m.on_send(k, 0);
            assert_eq!(v == Verdict::Lost, k % 2 == 1, "packet {k}");
            assert_eq!(m.in_bad_state(), k % 2 == 0);
        }
    }

    #[test]
    fn trace_wraps_or_holds() {
        let trace = vec![0.1, 0.2, 0.3];
        let wrap = params(
            DelayModel::Trace {
                delays_s: trace.clone(),
                repeat: true,
            },
            LossModel::None,
        );
        let hold = params(
            DelayModel::Trace {
                delays_s: trace,
                repeat: false,
            },
            LossModel::None,
        );
        let ms = |p: &LinkParams| -> Vec<u64> {
            delays_s(p, 1, 7)
                .iter()
                .map(|d| (d * 1e3).round() as u64)
                .collect()
        };
        assert_eq!(ms(&wrap), vec![100, 200, 300, 100, 200, 300, 100]);
        assert_eq!(ms(&hold), vec![100, 200, 300, 300, 300, 300, 300]);

        // A lost packet still consumes its trace entry (index = send count).
        let lossy = params(
            DelayModel::Trace {
                delays_s: vec![0.1, 0.2, 0.3],
                repeat: true,
            },
            LossModel::GilbertElliott {
                p_good_to_bad: 1.0,
                p_bad_to_good: 1.0,
                loss_good: 0.0,
                loss_bad: 1.0,
            },
        );
        let mut m = LinkModel::new(&lossy, 1, 0).unwrap();
        let got: Vec<_> = (0..4u64).map(|k| m.on_send(k, 0)).collect();
        let ms = |d: u64| Verdict::Deliver {
            at_ns: d * 1_000_000,
            requested_delay_ns: d * 1_000_000,
        };
        assert_eq!(got, vec![ms(100), Verdict::Lost, ms(300), Verdict::Lost]);
    }
}
