//! Each scenario's sweep, one [`ScenarioSweep`] impl per scenario marker:
//! its natural gain axis, how one cell is judged, and what the heat maps
//! and the summary call things.
//!
//! `two_mass_pd` and `wall_contact` are judged by their own criteria
//! ([`crate::criteria`]) on one run of the preset at the cell's settings.
//! How a vehicle cell is judged:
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

use config::Experiment;
use plant::Waveform;
use ptdpc::PcMode;
use teleop::{Scenario, TwoMassPd, Vehicle, WallContact};

use super::SweepError;
use crate::criteria;
use crate::engine::{SimRun, simulate, simulate_as};

/// Residual rms (fraction of the step amplitude) above which a cell is
/// called unstable. 10 % is far above what noise and load leave in a settled
/// loop here (well under 1 %) and far below a sustained oscillation.
pub const UNSTABLE_RESIDUAL_RATIO: f64 = 0.10;

/// A scenario's natural gain: the grid's second axis when none is given.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct GainAxis {
    /// The config key it sets.
    pub key: &'static str,
    /// Its values without `--gains` (`start:stop:n`).
    pub values: &'static str,
    /// The heat maps' axis label, with unit.
    pub label: &'static str,
    /// What the summary calls it ("highest stable ... per delay").
    pub name: &'static str,
}

/// What a scenario makes of one cell.
#[derive(Debug, Clone, PartialEq)]
pub struct CellVerdict {
    pub stable: bool,
    /// The figure the verdict was taken on.
    pub residual_ratio: f64,
    /// The value a heat map colours the cell with ([`ScenarioSweep::HEAT_LEGEND`]).
    pub heat: f64,
    /// The scenario's further CSV columns, in order (the same for every cell).
    pub columns: Vec<(&'static str, f64)>,
}

/// A scenario's knowledge of the sweep (as `report::ScenarioPlots` is of
/// its figures): what `telepass sweep` varies, judges and prints for it.
pub trait ScenarioSweep: Scenario {
    const GAIN: GainAxis;
    /// The stability criterion, as the summary states it.
    const CRITERION: &'static str;
    /// What the heat value is: the heat map's legend.
    const HEAT_LEGEND: &'static str;
    /// The heat value's name in the summary's medians.
    const HEAT_NAME: &'static str = Self::HEAT_LEGEND;
    /// Simulator runs one cell takes (the summary's cost line).
    const RUNS_PER_CELL: usize = 1;

    /// Judges `exp`, the experiment at one cell, under `mode`.
    fn evaluate(exp: &Experiment, mode: PcMode) -> Result<CellVerdict, SweepError>;

    /// The heat map's title for `mode`.
    fn heat_title(mode: PcMode) -> String {
        format!(
            "{}, {mode}: {} (X = unstable)",
            Self::KIND,
            Self::HEAT_LEGEND
        )
    }
}

impl ScenarioSweep for Vehicle {
    const GAIN: GainAxis = GainAxis {
        key: "coupling.feedback_gain_nm_per_lbf",
        values: "0.001:0.03:10",
        label: "force reflection gain (Nm/lbf)",
        name: "force-reflection gain",
    };
    const CRITERION: &'static str = "step test, residual ≤ 10 % of amplitude";
    const HEAT_LEGEND: &'static str = "∫|x_m − x_hd| / ∫|x_hd|";
    const HEAT_NAME: &'static str = "tracking error ratio";
    // The preset's tracking run and the step test.
    const RUNS_PER_CELL: usize = 2;

    fn evaluate(exp: &Experiment, mode: PcMode) -> Result<CellVerdict, SweepError> {
        let tracking = simulate(exp, mode, false)?;
        let step = simulate(&step_test_experiment(exp), mode, true)?;
        let residual = residual_ratio(&step, exp.reference.amplitude_rad);
        let m = &tracking.metrics;
        let tracking_error_ratio = if m.reference_abs_rad_s > 0.0 {
            m.iae_wheel_rad_s / m.reference_abs_rad_s
        } else {
            f64::NAN
        };
        Ok(CellVerdict {
            stable: residual.is_finite() && residual <= UNSTABLE_RESIDUAL_RATIO,
            residual_ratio: residual,
            heat: tracking_error_ratio,
            columns: vec![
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
        })
    }

    fn heat_title(mode: PcMode) -> String {
        format!("{mode}: wheel tracking error ratio (X = unstable)")
    }
}

impl ScenarioSweep for TwoMassPd {
    const GAIN: GainAxis = GainAxis {
        key: "two_mass_pd.kp_n_m",
        values: "5:100:10",
        label: "PD stiffness Kp (N/m)",
        name: "Kp",
    };
    const CRITERION: &'static str =
        "mode velocity envelope not growing from the 3rd to the 4th quarter, no saturation";
    const HEAT_LEGEND: &'static str = "log10 envelope growth q4/q3 (worse mode)";

    fn evaluate(exp: &Experiment, mode: PcMode) -> Result<CellVerdict, SweepError> {
        let m = simulate_as::<TwoMassPd>(exp, mode, false)?.metrics;
        let growth = criteria::two_mass_growth(&m);
        Ok(CellVerdict {
            stable: criteria::two_mass_stable(&m),
            residual_ratio: growth,
            heat: growth.max(1e-12).log10(),
            columns: vec![
                ("difference_growth", m.difference_growth),
                ("sum_growth", m.sum_growth),
                ("peak_difference_m", m.peak_difference_m),
                ("energy_final_j", m.energy_final_j),
                ("channel_absorbed_j", m.channel_absorbed_j),
                ("saturated_steps", m.saturated_steps as f64),
                ("master_pc_active_fraction", m.master_pc_active_fraction),
                ("slave_pc_active_fraction", m.slave_pc_active_fraction),
            ],
        })
    }
}

impl ScenarioSweep for WallContact {
    const GAIN: GainAxis = GainAxis {
        key: "wall_contact.wall.stiffness_n_m",
        values: "1000:20000:10",
        label: "wall stiffness (N/m)",
        name: "wall stiffness",
    };
    const CRITERION: &'static str =
        "contact kept through the last 40 %, force std ≤ 10 % of the human's push";
    const HEAT_LEGEND: &'static str = "contact force std / human push (tail)";

    fn evaluate(exp: &Experiment, mode: PcMode) -> Result<CellVerdict, SweepError> {
        let m = simulate_as::<WallContact>(exp, mode, false)?.metrics;
        Ok(CellVerdict {
            stable: criteria::wall_stable(&m),
            residual_ratio: m.contact_force_oscillation,
            heat: m.contact_force_oscillation,
            columns: vec![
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
        })
    }
}

/// The vehicle's step test of a cell (see the module docs).
pub fn step_test_experiment(exp: &Experiment) -> Experiment {
    let mut step = exp.clone();
    step.reference.waveform = Waveform::Step;
    step.reference.period_s = 2.0 * exp.duration_s.max(1e-3);
    step
}

/// Oscillation left in the step test: the standard deviation of the wheel
/// angle about its own mean over the last 40 % of a recorded run, relative
/// to the step amplitude. Taking the deviation about the mean (not about the
/// reference) keeps a steady offset, e.g. an operator who cannot push through
/// a stiff reflected force, from being mistaken for instability.
fn residual_ratio(run: &SimRun, amplitude: f64) -> f64 {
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
