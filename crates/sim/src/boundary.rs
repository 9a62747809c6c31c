//! The simulated stability boundary of `two_mass_pd`: the smallest one-way
//! delay, in whole loop periods, at which a mode's oscillation grows.
//!
//! The simulator delivers a sample sent at step `k` to the other side's
//! step `k + N` when the delay is `N h` (a delay between grid points acts
//! as the next whole step), so the boundary is searched on whole steps:
//! first doubling `N` from 1 until a run is unstable, then bisecting
//! between the last stable and the first unstable `N` until they are one
//! step apart. Stability only changes once along the delay axis for this
//! system (its one crossing frequency is always destabilising, see
//! `crates/analysis`), which is what makes the bisection valid.
//!
//! Each mode is excited on its own, and measured on its own, so the two
//! boundaries are found separately: the difference mode by opposite
//! offsets (`x0 = +a`, `-a`), the sum mode by a common push (`v0 = u` on
//! both). The two sides compute the same arithmetic (mirrored), so the
//! other mode stays exactly zero. Criterion: [`crate::criteria`] on that
//! mode's velocity envelope (third vs last quarter of the run), with the
//! passivity controllers off. The link is replaced by a lossless constant
//! delay without relay quantisation.

use config::Experiment;
use ptdpc::PcMode;
use teleop::TwoMassPd;

use crate::criteria::two_mass_mode_stable;
use crate::engine::{SimError, simulate_as};
use crate::sweep::SweepError;

/// Offset (m) and push (m/s) of the single-mode excitations: small against
/// any force limit, large against rounding.
pub const OFFSET_M: f64 = 0.01;
pub const PUSH_M_S: f64 = 0.01;

/// Which mode a search excites and watches.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PdMode {
    /// `x_m - x_s`.
    Difference,
    /// `x_m + x_s`.
    Sum,
}

names::names!(PdMode { Difference => "difference", Sum => "sum" });

/// What one search found.
#[derive(Debug, Clone, PartialEq)]
pub struct Boundary {
    pub mode: PdMode,
    /// Smallest unstable whole-step delay; `None`: stable up to `max_steps`.
    pub critical_steps: Option<u64>,
    /// The loop period (s).
    pub step_s: f64,
    /// Largest delay searched (steps).
    pub max_steps: u64,
    /// Runs simulated.
    pub runs: u32,
}

impl Boundary {
    pub fn critical_delay_s(&self) -> Option<f64> {
        self.critical_steps.map(|n| n as f64 * self.step_s)
    }
}

/// The experiment of one probe: the mode's excitation, a constant delay of
/// `steps` periods each way, no loss, no relay.
pub fn probe_experiment(
    exp: &Experiment,
    mode: PdMode,
    steps: u64,
    step_s: f64,
) -> Result<Experiment, SweepError> {
    let (xm, xs, v) = match mode {
        PdMode::Difference => (OFFSET_M, -OFFSET_M, 0.0),
        PdMode::Sum => (0.0, 0.0, PUSH_M_S),
    };
    let delay = format!("{:?}", steps as f64 * step_s);
    let mut ov: Vec<(String, String)> = vec![
        ("two_mass_pd.x0_master_m".into(), format!("{xm:?}")),
        ("two_mass_pd.x0_slave_m".into(), format!("{xs:?}")),
        ("two_mass_pd.v0_master_m_s".into(), format!("{v:?}")),
        ("two_mass_pd.v0_slave_m_s".into(), format!("{v:?}")),
    ];
    for dir in ["forward", "backward"] {
        for (k, val) in [
            ("delay", "constant".to_string()),
            ("delay_s", delay.clone()),
            ("loss", "none".to_string()),
            ("relay_period_s", "none".to_string()),
        ] {
            ov.push((format!("link.{dir}.{k}"), val));
        }
    }
    Ok(exp.with_overrides(&ov)?)
}

/// Whether the mode is stable with a delay of `steps` periods (controllers off).
pub fn probe(exp: &Experiment, mode: PdMode, steps: u64, step_s: f64) -> Result<bool, SweepError> {
    let e = probe_experiment(exp, mode, steps, step_s)?;
    let m = simulate_as::<TwoMassPd>(&e, PcMode::Off, false)?.metrics;
    let growth = match mode {
        PdMode::Difference => m.difference_growth,
        PdMode::Sum => m.sum_growth,
    };
    Ok(two_mass_mode_stable(growth, &m))
}

/// Searches the mode's boundary up to `max_steps` of delay.
pub fn critical_steps(
    exp: &Experiment,
    mode: PdMode,
    max_steps: u64,
) -> Result<Boundary, SweepError> {
    let step_ns = config::period_ns(exp.master_hz).ok_or(SimError::Rate {
        master_hz: exp.master_hz,
        slave_hz: exp.slave_hz,
    })?;
    let step_s = step_ns as f64 * 1e-9;
    let mut runs = 0;
    let stable = |n: u64, runs: &mut u32| {
        *runs += 1;
        probe(exp, mode, n, step_s)
    };
    let done = |critical_steps, runs| Boundary {
        mode,
        critical_steps,
        step_s,
        max_steps,
        runs,
    };
    if !stable(1, &mut runs)? {
        return Ok(done(Some(1), runs));
    }
    let (mut lo, mut hi) = (1u64, 2u64);
    loop {
        if hi > max_steps {
            if lo >= max_steps || stable(max_steps, &mut runs)? {
                return Ok(done(None, runs));
            }
            hi = max_steps;
            break;
        }
        if !stable(hi, &mut runs)? {
            break;
        }
        lo = hi;
        hi *= 2;
    }
    while hi - lo > 1 {
        let mid = lo + (hi - lo) / 2;
        if stable(mid, &mut runs)? {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Ok(done(Some(hi), runs))
}
