//! Stability and tracking over a grid of delay × a scenario's gain (and
//! any other config keys), for every passivity mode, in parallel.
//!
//! What a scenario's cell means (its natural gain axis, how a cell is
//! judged, the heat map's value, the summary's words) is the scenario's own
//! [`ScenarioSweep`] impl, in [`scenarios`]; this module is the grid.

use crate::engine::SimError;
use config::Experiment;
use link::DelayModel;
use ptdpc::PcMode;
use rayon::prelude::*;
use serde::Serialize;

pub mod scenarios;

pub use scenarios::{
    CellVerdict, GainAxis, ScenarioSweep, UNSTABLE_RESIDUAL_RATIO, step_test_experiment,
};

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

/// One cell of a sweep, whatever the scenario.
#[derive(Debug, Clone, Serialize)]
pub struct CellResult {
    pub pc: PcMode,
    pub point: Vec<(String, f64)>,
    pub stable: bool,
    /// The figure the stability verdict was taken on (see [`crate::criteria`]).
    pub residual_ratio: f64,
    /// The value a heat map colours the cell with ([`ScenarioSweep::HEAT_LEGEND`]).
    pub heat: f64,
    /// The scenario's further CSV columns, in order.
    pub columns: Vec<(&'static str, f64)>,
}

/// One cell: the scenario's verdict on the experiment at `point`.
pub fn evaluate_cell<S: ScenarioSweep>(
    base: &Experiment,
    point: &[(String, f64)],
    mode: PcMode,
) -> Result<CellResult, SweepError> {
    let exp = cell_experiment(base, point)?;
    let CellVerdict {
        stable,
        residual_ratio,
        heat,
        columns,
    } = S::evaluate(&exp, mode)?;
    Ok(CellResult {
        pc: mode,
        point: point.to_vec(),
        stable,
        residual_ratio,
        heat,
        columns,
    })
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

/// Evaluates every grid point for every mode, in parallel on all cores;
/// `base` must describe scenario `S`. `tick` is called once per finished
/// cell (for a progress bar).
pub fn run_sweep<S: ScenarioSweep>(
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
            let r = evaluate_cell::<S>(base, point, *mode);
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
