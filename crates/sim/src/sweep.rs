//! Stability and tracking over a grid of delay × force-reflection gain (and
//! any other config keys), for every passivity mode, in parallel.
//!
//! The scenarios `two_mass_pd` and `wall_contact` are judged by their own
//! criteria ([`crate::criteria`]) on one run of the preset at the cell's
//! settings; their natural gain axis is the PD stiffness and the wall
//! stiffness ([`default_gain_axis`]). How a vehicle cell is judged:
//! - **stable** comes from a step test at the cell's settings: the reference
//!   is a constant step of the preset's amplitude (the `step` waveform with a
//!   period twice the run, so it never flips back), the operator PID pulls
//!   the wheel onto it, and after the first 60 % of the run the residual
//!   over the remaining 40 % is compared with the step
//!   amplitude, where the residual is the wheel angle's standard deviation
//!   about its own mean over that window. A stable loop settles, so the
//!   residual is small (a steady offset does not count); a loop that the
//!   delayed force reflection drives into a self-sustained oscillation keeps
//!   a residual of the order of the oscillation. Unstable when the residual exceeds
//!   [`UNSTABLE_RESIDUAL_RATIO`] of the amplitude. The channel's net energy
//!   in that run is reported beside it (negative = the channel generated
//!   energy).
//! - **tracking** comes from the preset's own tracking run at the cell's
//!   settings: `iae_wheel / ∫|x_hd|`, the wheel's integrated error relative
//!   to the reference's size (0 = perfect, 1 = as bad as not moving). It
//!   shows when a controller buys stability by damping the operator into
//!   immobility.

use crate::criteria;
use crate::engine::{SimError, simulate, simulate_as};
use config::{Experiment, ScenarioKind};
use link::DelayModel;
use plant::Waveform;
use ptdpc::PcMode;
use rayon::prelude::*;
use serde::Serialize;
use teleop::{TwoMassPd, WallContact};

/// Residual rms (fraction of the step amplitude) above which a cell is
/// called unstable. 10 % is far above what noise and load leave in a settled
/// loop here (well under 1 %) and far below a sustained oscillation.
pub const UNSTABLE_RESIDUAL_RATIO: f64 = 0.10;

/// One axis of the grid: a named parameter and its values.
#[derive(Debug, Clone, PartialEq)]
pub struct Axis {
    /// `delay_s` (mean one-way delay, both directions), or a dotted config key.
    pub key: String,
    pub values: Vec<f64>,
}

/// Sets the mean one-way delay of both directions, keeping each model's
/// shape (jitter width, truncation, trace shape scaled).
pub fn set_mean_delay(exp: &mut Experiment, delay_s: f64) {
    for link in [&mut exp.link_forward, &mut exp.link_backward] {
        link.delay = match &link.delay {
            DelayModel::Constant { .. } => DelayModel::Constant { delay_s },
            DelayModel::Uniform {
                min_s,
                max_s,
                correlation,
            } => {
                let half = 0.5 * (max_s - min_s);
                let lo = (delay_s - half).max(0.0);
                DelayModel::Uniform {
                    min_s: lo,
                    max_s: lo + 2.0 * half,
                    correlation: *correlation,
                }
            }
            DelayModel::Normal {
                std_s,
                min_s,
                correlation,
                ..
            } => DelayModel::Normal {
                mean_s: delay_s,
                std_s: *std_s,
                min_s: min_s.min(delay_s),
                correlation: *correlation,
            },
            DelayModel::Trace { delays_s, repeat } => {
                let mean = delays_s.iter().sum::<f64>() / delays_s.len().max(1) as f64;
                let k = if mean > 0.0 { delay_s / mean } else { 0.0 };
                DelayModel::Trace {
                    delays_s: delays_s.iter().map(|d| d * k).collect(),
                    repeat: *repeat,
                }
            }
        };
    }
}

#[derive(Debug, thiserror::Error)]
pub enum SweepError {
    #[error(transparent)]
    Sim(#[from] SimError),
    #[error(transparent)]
    Config(#[from] config::ConfigError),
}

/// The experiment at one grid point.
pub fn cell_experiment(
    base: &Experiment,
    point: &[(String, f64)],
) -> Result<Experiment, SweepError> {
    let overrides: Vec<(String, String)> = point
        .iter()
        .filter(|(k, _)| k != "delay_s")
        .map(|(k, v)| (k.clone(), format!("{v:?}")))
        .collect();
    let mut exp = if overrides.is_empty() {
        base.clone()
    } else {
        base.with_overrides(&overrides)?
    };
    if let Some((_, d)) = point.iter().find(|(k, _)| k == "delay_s") {
        set_mean_delay(&mut exp, *d);
    }
    Ok(exp)
}

/// The step test of a cell (see the module docs).
pub fn step_test_experiment(exp: &Experiment) -> Experiment {
    let mut step = exp.clone();
    step.reference.waveform = Waveform::Step;
    step.reference.period_s = 2.0 * exp.duration_s.max(1e-3);
    step
}

/// One cell of a sweep, whatever the scenario.
#[derive(Debug, Clone, Serialize)]
pub struct CellResult {
    pub pc: &'static str,
    pub point: Vec<(String, f64)>,
    pub stable: bool,
    /// The figure the stability verdict was taken on (see [`crate::criteria`]).
    pub residual_ratio: f64,
    /// The value a heat map colours the cell with ([`heat_legend`]).
    pub heat: f64,
    /// The scenario's further CSV columns, in order.
    pub columns: Vec<(&'static str, f64)>,
}

/// Oscillation left in the step test: the standard deviation of the wheel
/// angle about its own mean over the last 40 % of a recorded run, relative
/// to the step amplitude. Taking the deviation about the mean (not about the
/// reference) keeps a steady offset, e.g. an operator who cannot push through
/// a stiff reflected force, from being mistaken for instability.
fn residual_ratio(run: &crate::SimRun, amplitude: f64) -> f64 {
    let n = run.master.len();
    let tail = &run.master[n * 6 / 10..];
    if tail.is_empty() || amplitude <= 0.0 {
        return f64::NAN;
    }
    let len = tail.len() as f64;
    let mean = tail.iter().map(|r| r.x_m_rad).sum::<f64>() / len;
    let var = tail.iter().map(|r| (r.x_m_rad - mean).powi(2)).sum::<f64>() / len;
    var.sqrt() / amplitude
}

/// The grid's second axis when none is given: the config key and the values
/// (`start:stop:n`) of each scenario's natural gain, and its label.
pub fn default_gain_axis(kind: ScenarioKind) -> (&'static str, &'static str, &'static str) {
    match kind {
        ScenarioKind::Vehicle => (
            "coupling.feedback_gain_nm_per_lbf",
            "0.001:0.03:10",
            "force reflection gain (Nm/lbf)",
        ),
        ScenarioKind::TwoMassPd => ("two_mass_pd.kp_n_m", "5:100:10", "PD stiffness Kp (N/m)"),
        ScenarioKind::WallContact => (
            "wall_contact.wall.stiffness_n_m",
            "1000:20000:10",
            "wall stiffness (N/m)",
        ),
    }
}

/// What a heat map of a scenario's sweep shows in its cells.
pub fn heat_legend(kind: ScenarioKind) -> &'static str {
    match kind {
        ScenarioKind::Vehicle => "∫|x_m − x_hd| / ∫|x_hd|",
        ScenarioKind::TwoMassPd => "log10 envelope growth q4/q3 (worse mode)",
        ScenarioKind::WallContact => "contact force std / human push (tail)",
    }
}

pub fn evaluate_cell(
    base: &Experiment,
    point: &[(String, f64)],
    mode: PcMode,
) -> Result<CellResult, SweepError> {
    let exp = cell_experiment(base, point)?;
    let (stable, residual_ratio, heat, columns) = match exp.scenario {
        ScenarioKind::Vehicle => vehicle_cell(&exp, mode)?,
        ScenarioKind::TwoMassPd => {
            let m = simulate_as::<TwoMassPd>(&exp, mode, false)?.metrics;
            let growth = criteria::two_mass_growth(&m);
            (
                criteria::two_mass_stable(&m),
                growth,
                growth.max(1e-12).log10(),
                vec![
                    ("difference_growth", m.difference_growth),
                    ("sum_growth", m.sum_growth),
                    ("peak_difference_m", m.peak_difference_m),
                    ("energy_final_j", m.energy_final_j),
                    ("channel_absorbed_j", m.channel_absorbed_j),
                    ("saturated_steps", m.saturated_steps as f64),
                    ("master_pc_active_fraction", m.master_pc_active_fraction),
                    ("slave_pc_active_fraction", m.slave_pc_active_fraction),
                ],
            )
        }
        ScenarioKind::WallContact => {
            let m = simulate_as::<WallContact>(&exp, mode, false)?.metrics;
            (
                criteria::wall_stable(&m),
                m.contact_force_oscillation,
                m.contact_force_oscillation,
                vec![
                    ("contact_losses_tail", m.contact_losses_tail as f64),
                    ("contact_fraction_tail", m.contact_fraction_tail),
                    ("contact_force_tail_mean_n", m.contact_force_tail_mean_n),
                    ("contact_force_fidelity", m.contact_force_fidelity),
                    ("penetration_max_m", m.penetration_max_m),
                    ("human_effort_ns", m.human_effort_ns),
                    ("net_channel_j", m.net_channel_j),
                    ("drift_max_m", m.drift_max_m),
                    ("master_pc_active_fraction", m.master_pc_active_fraction),
                    ("slave_pc_active_fraction", m.slave_pc_active_fraction),
                ],
            )
        }
    };
    Ok(CellResult {
        pc: mode.name(),
        point: point.to_vec(),
        stable,
        residual_ratio,
        heat,
        columns,
    })
}

type Cell = (bool, f64, f64, Vec<(&'static str, f64)>);

/// The vehicle: the step test for stability, the preset's run for tracking.
fn vehicle_cell(exp: &Experiment, mode: PcMode) -> Result<Cell, SweepError> {
    let tracking = simulate(exp, mode, false)?;
    let step_exp = step_test_experiment(exp);
    let step = simulate(&step_exp, mode, true)?;
    let residual = residual_ratio(&step, exp.reference.amplitude_rad);
    let m = &tracking.metrics;
    let tracking_error_ratio = if m.reference_abs_rad_s > 0.0 {
        m.iae_wheel_rad_s / m.reference_abs_rad_s
    } else {
        f64::NAN
    };
    Ok((
        residual.is_finite() && residual <= UNSTABLE_RESIDUAL_RATIO,
        residual,
        tracking_error_ratio,
        vec![
            (
                "step_net_channel_j",
                step.metrics.channel_energy_j.net_channel_j,
            ),
            ("tracking_error_ratio", tracking_error_ratio),
            ("human_effort_nms", m.human_effort_nms),
            ("iae_command_rad_s", m.iae_command_rad_s),
            ("iae_actual_rad_s", m.iae_actual_rad_s),
            ("master_pc_active_fraction", m.master_pc_active_fraction),
            ("slave_pc_active_fraction", m.slave_pc_active_fraction),
        ],
    ))
}

/// Every combination of the axes' values (first axis varies slowest).
pub fn grid_points(axes: &[Axis]) -> Vec<Vec<(String, f64)>> {
    let mut points: Vec<Vec<(String, f64)>> = vec![Vec::new()];
    for axis in axes {
        points = points
            .into_iter()
            .flat_map(|p| {
                axis.values.iter().map(move |v| {
                    let mut q = p.clone();
                    q.push((axis.key.clone(), *v));
                    q
                })
            })
            .collect();
    }
    points
}

/// Evaluates every grid point for every mode, in parallel on all cores.
/// `tick` is called once per finished cell (for a progress bar).
pub fn run_sweep(
    base: &Experiment,
    axes: &[Axis],
    modes: &[PcMode],
    tick: &(dyn Fn() + Sync),
) -> Result<Vec<CellResult>, SweepError> {
    let points = grid_points(axes);
    let jobs: Vec<(PcMode, &Vec<(String, f64)>)> = modes
        .iter()
        .flat_map(|m| points.iter().map(move |p| (*m, p)))
        .collect();
    jobs.par_iter()
        .map(|(mode, point)| {
            let r = evaluate_cell(base, point, *mode);
            tick();
            r
        })
        .collect()
}

/// Parses `start:stop:n` (n evenly spaced values, inclusive) or `a,b,c`.
pub fn parse_values(spec: &str) -> Result<Vec<f64>, String> {
    let num = |s: &str| {
        s.trim()
            .parse::<f64>()
            .ok()
            .filter(|v| v.is_finite())
            .ok_or_else(|| format!("{s:?} is not a finite number"))
    };
    let parts: Vec<&str> = spec.split(':').collect();
    match parts.as_slice() {
        [a, b, n] => {
            let (a, b) = (num(a)?, num(b)?);
            let n: usize = n
                .trim()
                .parse()
                .ok()
                .filter(|n| *n >= 1)
                .ok_or_else(|| format!("{n:?} is not a count ≥ 1"))?;
            if n == 1 {
                return Ok(vec![a]);
            }
            Ok((0..n)
                .map(|i| a + (b - a) * i as f64 / (n - 1) as f64)
                .collect())
        }
        [_] => spec.split(',').map(num).collect(),
        _ => Err(format!("{spec:?}: expected start:stop:n or a,b,c")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn value_specs() {
        assert_eq!(parse_values("0:1:3").unwrap(), vec![0.0, 0.5, 1.0]);
        assert_eq!(parse_values("1,2.5").unwrap(), vec![1.0, 2.5]);
        assert!(parse_values("0:1").is_err());
        assert!(parse_values("a,b").is_err());
        assert!(parse_values("0:1:0").is_err());
        assert!(parse_values("nan").is_err());
    }

    #[test]
    fn grid_is_cartesian_product() {
        let axes = vec![
            Axis {
                key: "a".into(),
                values: vec![1.0, 2.0],
            },
            Axis {
                key: "b".into(),
                values: vec![3.0, 4.0, 5.0],
            },
        ];
        let g = grid_points(&axes);
        assert_eq!(g.len(), 6);
        assert_eq!(g[0], vec![("a".to_string(), 1.0), ("b".to_string(), 3.0)]);
        assert_eq!(g[5], vec![("a".to_string(), 2.0), ("b".to_string(), 5.0)]);
    }
}
