//! Robustness sweep: random draws of plant and link parameters around a
//! preset, each run with the controllers off and with PTDPC, counting how
//! often PTDPC lowers the human effort, the command error, and both.
//!
//! A draw scales each plant parameter by an independent uniform factor in
//! [1 − spread, 1 + spread] (wheel inertia and friction, operator gains,
//! servo time constant and rate limit, road stiffness and damping) and sets
//! the mean one-way delay of both directions uniformly in the delay range.
//! Draws come from the seeded generator, so a perturbation study repeats.

use crate::engine::{SimError, simulate};
use crate::sweep::set_mean_delay;
use config::Experiment;
use ptdpc::PcMode;
use rayon::prelude::*;
use seeded::Rng;
use serde::Serialize;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PerturbSpec {
    pub draws: usize,
    /// Relative half-width of the plant parameter spread (0.25 = ±25 %).
    pub spread: f64,
    pub delay_min_s: f64,
    pub delay_max_s: f64,
    pub seed: u64,
}

impl Default for PerturbSpec {
    fn default() -> Self {
        Self {
            draws: 100,
            spread: 0.25,
            delay_min_s: 0.1,
            delay_max_s: 0.3,
            seed: 1,
        }
    }
}

#[derive(Debug, Clone, Serialize)]
pub struct DrawResult {
    pub draw: usize,
    pub mean_delay_s: f64,
    pub inertia_kg_m2: f64,
    pub road_stiffness_lbf_rad: f64,
    pub effort_off_nms: f64,
    pub effort_on_nms: f64,
    pub iae_off_rad_s: f64,
    pub iae_on_rad_s: f64,
    pub effort_ratio: f64,
    pub iae_ratio: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct PerturbSummary {
    pub draws: usize,
    pub spread: f64,
    pub delay_min_s: f64,
    pub delay_max_s: f64,
    pub seed: u64,
    pub fraction_lower_effort: f64,
    pub fraction_lower_error: f64,
    pub fraction_both: f64,
    pub median_effort_ratio: f64,
    pub median_iae_ratio: f64,
}

/// The experiment of draw `i` (independent of the other draws).
pub fn draw_experiment(base: &Experiment, spec: &PerturbSpec, i: usize) -> Experiment {
    let mut rng = Rng::derive(spec.seed, 1000 + i as u64);
    let mut f = || rng.uniform_in(1.0 - spec.spread, 1.0 + spec.spread);
    let mut e = base.clone();
    e.wheel.inertia_kg_m2 *= f();
    e.wheel.viscous_nm_s_rad *= f();
    e.operator.kp *= f();
    e.operator.ki *= f();
    e.operator.kd *= f();
    e.steering.time_constant_s *= f();
    e.steering.rate_limit_rad_s *= f();
    e.road.stiffness_lbf_rad *= f();
    e.road.damping_lbf_s_rad *= f();
    let delay = rng.uniform_in(spec.delay_min_s, spec.delay_max_s);
    set_mean_delay(&mut e, delay);
    e.seed = base.seed.wrapping_add(i as u64);
    e
}

pub fn run_perturb(
    base: &Experiment,
    spec: &PerturbSpec,
    tick: &(dyn Fn() + Sync),
) -> Result<(Vec<DrawResult>, PerturbSummary), SimError> {
    let draws: Result<Vec<DrawResult>, SimError> = (0..spec.draws)
        .into_par_iter()
        .map(|i| {
            let e = draw_experiment(base, spec, i);
            let off = simulate(&e, PcMode::Off, false)?.metrics;
            let on = simulate(&e, PcMode::Ptdpc, false)?.metrics;
            tick();
            let mean_delay_s = match &e.link_forward.delay {
                link::DelayModel::Constant { delay_s } => *delay_s,
                link::DelayModel::Normal { mean_s, .. } => *mean_s,
                link::DelayModel::Uniform { min_s, max_s, .. } => 0.5 * (min_s + max_s),
                link::DelayModel::Trace { delays_s, .. } => {
                    delays_s.iter().sum::<f64>() / delays_s.len().max(1) as f64
                }
            };
            Ok(DrawResult {
                draw: i,
                mean_delay_s,
                inertia_kg_m2: e.wheel.inertia_kg_m2,
                road_stiffness_lbf_rad: e.road.stiffness_lbf_rad,
                effort_off_nms: off.human_effort_nms,
                effort_on_nms: on.human_effort_nms,
                iae_off_rad_s: off.iae_command_rad_s,
                iae_on_rad_s: on.iae_command_rad_s,
                effort_ratio: on.human_effort_nms / off.human_effort_nms,
                iae_ratio: on.iae_command_rad_s / off.iae_command_rad_s,
            })
        })
        .collect();
    let draws = draws?;
    let n = draws.len().max(1) as f64;
    let count = |p: &dyn Fn(&DrawResult) -> bool| draws.iter().filter(|d| p(d)).count() as f64 / n;
    let summary = PerturbSummary {
        draws: draws.len(),
        spread: spec.spread,
        delay_min_s: spec.delay_min_s,
        delay_max_s: spec.delay_max_s,
        seed: spec.seed,
        fraction_lower_effort: count(&|d| d.effort_on_nms < d.effort_off_nms),
        fraction_lower_error: count(&|d| d.iae_on_rad_s < d.iae_off_rad_s),
        fraction_both: count(&|d| {
            d.effort_on_nms < d.effort_off_nms && d.iae_on_rad_s < d.iae_off_rad_s
        }),
        median_effort_ratio: median(draws.iter().map(|d| d.effort_ratio).collect()),
        median_iae_ratio: median(draws.iter().map(|d| d.iae_ratio).collect()),
    };
    Ok((draws, summary))
}

fn median(mut v: Vec<f64>) -> f64 {
    v.retain(|x| x.is_finite());
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let m = v.len() / 2;
    if v.len().is_multiple_of(2) {
        0.5 * (v[m - 1] + v[m])
    } else {
        v[m]
    }
}
