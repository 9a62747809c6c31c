//! `telepass analyze`: the analytic stability boundary of a linear scenario
//! (`two_mass_pd`) beside the one the simulator finds.
//!
//! Per mode: the continuous critical one-way delay `T*` and crossing
//! frequency `w*` from the characteristic equation, the sampled loop's
//! critical delay `N_crit h` (the simulator's own discretisation, see
//! `crates/analysis`), the bound on `|T*_h - T*|` the discretisation allows
//! (`analysis::discretisation_bound_s`), and the simulated boundary
//! (`sim::boundary`: bisection over whole-step delays, the mode excited on
//! its own, unstable when its velocity envelope grows from the third to the
//! last quarter of the run). The simulated and the sampled boundary are the
//! same discrete system, so they must agree exactly (0 steps); the
//! simulated one must lie within the bound of the continuous `T*`.

use super::common::load_experiment;
use analysis::{Mode, PdParams};
use anyhow::{Context, Result, bail};
use config::ScenarioKind;
use serde_json::{Value, json};
use sim::boundary::{Boundary, PdMode, critical_steps};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Debug, clap::Args)]
pub struct AnalyzeArgs {
    /// Experiment TOML of a linear scenario (two_mass_pd).
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// Print JSON instead of a table.
    #[arg(long)]
    json: bool,
    /// Longest one-way delay the simulated search tries (s).
    #[arg(long, value_name = "S", default_value_t = 4.0)]
    max_delay: f64,
}

/// What the criterion is, in words (printed and in the JSON).
const CRITERION: &str = "passivity controllers off, lossless constant delay of N whole loop periods each way; \
    the mode excited alone (difference: x0 = +1 cm / -1 cm; sum: both pushed at 1 cm/s); \
    unstable when the mode velocity's largest magnitude in the last quarter of the run exceeds \
    that in the third quarter (and 1e-9 of its peak: below that it has settled to rounding), \
    or the coupling force saturates; bisection on N to one step";

struct ModeRow {
    mode: Mode,
    continuous: Option<analysis::Crossing>,
    discrete: Option<analysis::DiscreteCrossing>,
    bound_s: Option<f64>,
    simulated: Boundary,
}

impl ModeRow {
    fn sim_s(&self) -> Option<f64> {
        self.simulated.critical_delay_s()
    }

    /// Simulated vs sampled: the same steps (or both never unstable).
    fn sim_matches_discrete(&self) -> bool {
        match (self.simulated.critical_steps, self.discrete) {
            (Some(n), Some(d)) => n == d.steps as u64,
            // The search stops at its limit: a sampled boundary beyond it
            // cannot be seen, one inside it must have been.
            (None, Some(d)) => d.steps as u64 > self.simulated.max_steps,
            (None, None) => true,
            (Some(_), None) => false,
        }
    }

    fn sim_within_bound(&self) -> bool {
        match (self.sim_s(), self.continuous, self.bound_s) {
            (Some(s), Some(c), Some(b)) => (s - c.critical_delay_s).abs() <= b,
            (None, None, _) => true,
            (None, Some(c), _) => {
                c.critical_delay_s > self.simulated.max_steps as f64 * self.simulated.step_s
            }
            _ => false,
        }
    }
}

pub fn run(args: AnalyzeArgs) -> Result<ExitCode> {
    let exp = load_experiment(args.config.as_deref())?;
    if exp.scenario != ScenarioKind::TwoMassPd {
        bail!(
            "{}: scenario.kind = \"{}\" has no linear characteristic equation to analyse; analyze supports two_mass_pd",
            exp.origin,
            exp.scenario
        );
    }
    if !(args.max_delay.is_finite() && args.max_delay > 0.0) {
        bail!(
            "--max-delay {}: must be a positive number of seconds",
            args.max_delay
        );
    }
    let t = &exp.two_mass_pd;
    let params = PdParams {
        mass_kg: t.mass_kg,
        damping_n_s_m: t.damping_n_s_m,
        kp_n_m: t.kp_n_m,
        kd_n_s_m: t.kd_n_s_m,
    };
    let h = config::period_ns(exp.master_hz).context("rates.master_hz gives no loop period")?
        as f64
        * 1e-9;
    let max_steps = ((args.max_delay / h).round() as u64).max(2);
    let mut rows = Vec::new();
    for (mode, pd) in [
        (Mode::Difference, PdMode::Difference),
        (Mode::Sum, PdMode::Sum),
    ] {
        let continuous = analysis::critical_delay(&params, mode)?;
        let discrete = analysis::discrete_critical_delay(&params, mode, h)?;
        let bound_s = match continuous {
            Some(_) => Some(analysis::discretisation_bound_s(&params, mode, h)?),
            None => None,
        };
        let simulated = critical_steps(&exp, pd, max_steps)
            .with_context(|| format!("simulating the {} mode's boundary", mode.name()))?;
        rows.push(ModeRow {
            mode,
            continuous,
            discrete,
            bound_s,
            simulated,
        });
    }
    let agree = rows
        .iter()
        .all(|r| r.sim_matches_discrete() && r.sim_within_bound());
    if args.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&to_json(&exp, &params, h, max_steps, &rows, agree))?
        );
    } else {
        print_table(&exp, &params, h, max_steps, &rows, agree);
    }
    Ok(if agree {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}

fn first<T: Copy>(rows: &[ModeRow], f: impl Fn(&ModeRow) -> Option<T>) -> Option<T> {
    // The difference mode is always the critical one for this structure
    // (see crates/analysis); the system's boundary is the smallest of the two.
    rows.iter().filter_map(f).next()
}

fn system_min(rows: &[ModeRow], f: impl Fn(&ModeRow) -> Option<f64>) -> Option<f64> {
    rows.iter().filter_map(f).reduce(f64::min)
}

fn to_json(
    exp: &config::Experiment,
    p: &PdParams,
    h: f64,
    max_steps: u64,
    rows: &[ModeRow],
    agree: bool,
) -> Value {
    let modes: Vec<Value> = rows
        .iter()
        .map(|r| {
            json!({
                "name": r.mode.name(),
                "critical_delay_s": r.continuous.map(|c| c.critical_delay_s),
                "crossing_rad_s": r.continuous.map(|c| c.crossing_rad_s),
                "discrete_critical_delay_s": r.discrete.map(|d| d.critical_delay_s),
                "discrete_steps": r.discrete.map(|d| d.steps),
                "discretisation_bound_s": r.bound_s,
                "simulated_critical_delay_s": r.sim_s(),
                "simulated_steps": r.simulated.critical_steps,
                "simulated_runs": r.simulated.runs,
                "sim_minus_discrete_s": r.sim_s().zip(r.discrete).map(|(s, d)| s - d.critical_delay_s),
                "sim_minus_continuous_s": r.sim_s().zip(r.continuous).map(|(s, c)| s - c.critical_delay_s),
                "sim_matches_discrete": r.sim_matches_discrete(),
                "sim_within_bound": r.sim_within_bound(),
            })
        })
        .collect();
    let system_sim = system_min(rows, ModeRow::sim_s);
    let system_cont = system_min(rows, |r| r.continuous.map(|c| c.critical_delay_s));
    json!({
        "scenario": exp.scenario.name(),
        "config": exp.origin,
        "params": {
            "mass_kg": p.mass_kg,
            "damping_n_s_m": p.damping_n_s_m,
            "kp_n_m": p.kp_n_m,
            "kd_n_s_m": p.kd_n_s_m,
        },
        "step_s": h,
        "modes": modes,
        "critical_delay_s": system_cont,
        "crossing_rad_s": first(rows, |r| r.continuous.map(|c| c.crossing_rad_s)),
        "discrete_critical_delay_s": system_min(rows, |r| r.discrete.map(|d| d.critical_delay_s)),
        "simulated_critical_delay_s": system_sim,
        "difference_s": system_sim.zip(system_cont).map(|(s, c)| s - c),
        "tolerance_s": first(rows, |r| r.bound_s),
        "tolerance_vs_discrete_s": 0.0,
        "criterion": CRITERION,
        "search": {
            "max_delay_s": max_steps as f64 * h,
            "run_s": exp.duration_s,
        },
        "agree": agree,
    })
}

fn opt(v: Option<f64>, digits: usize) -> String {
    v.map_or_else(|| "none".to_string(), |x| format!("{x:.digits$}"))
}

fn print_table(
    exp: &config::Experiment,
    p: &PdParams,
    h: f64,
    max_steps: u64,
    rows: &[ModeRow],
    agree: bool,
) {
    println!(
        "{}: m = {} kg, b = {} N s/m, Kp = {} N/m, Kd = {} N s/m; loop period h = {} ms",
        exp.origin,
        p.mass_kg,
        p.damping_n_s_m,
        p.kp_n_m,
        p.kd_n_s_m,
        h * 1e3
    );
    println!(
        "{:<11}{:>12}{:>12}{:>14}{:>14}{:>12}{:>14}{:>12}",
        "mode",
        "T* (s)",
        "w* (rad/s)",
        "sampled (s)",
        "simulated (s)",
        "sim-sampled",
        "sim - T* (s)",
        "bound (s)"
    );
    for r in rows {
        let sim = r.sim_s();
        let vs_discrete = match (r.simulated.critical_steps, r.discrete) {
            (Some(n), Some(d)) => format!("{:+} steps", n as i64 - d.steps as i64),
            _ => "—".to_string(),
        };
        let vs_cont = sim
            .zip(r.continuous)
            .map(|(s, c)| format!("{:+.6}", s - c.critical_delay_s));
        println!(
            "{:<11}{:>12}{:>12}{:>14}{:>14}{:>12}{:>14}{:>12}",
            r.mode.name(),
            opt(r.continuous.map(|c| c.critical_delay_s), 6),
            opt(r.continuous.map(|c| c.crossing_rad_s), 4),
            opt(r.discrete.map(|d| d.critical_delay_s), 3),
            opt(sim, 3),
            vs_discrete,
            vs_cont.unwrap_or_else(|| "—".to_string()),
            opt(r.bound_s, 6),
        );
    }
    println!(
        "simulated boundary: {CRITERION} (searched up to {:.3} s, runs of {} s)",
        max_steps as f64 * h,
        exp.duration_s
    );
    println!(
        "{}",
        if agree {
            "agree: the simulated boundary equals the sampled prediction and lies within the discretisation bound of T*"
        } else {
            "DISAGREE: see the columns above"
        }
    );
}
