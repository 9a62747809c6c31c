//! Figures of the scenario library besides the paper's vehicle, and the
//! [`ScenarioPlots`] seam the commands draw any scenario's figures and
//! metrics table through.

use std::path::{Path, PathBuf};

use teleop::two_mass::{TwoMassMasterRow, TwoMassSlaveRow};
use teleop::wall::{WallMasterRow, WallSlaveRow};
use teleop::{Scenario, TwoMassPd, Vehicle, WallContact};

use super::lines::{Line, LineFigure, Panel};
use super::{line, line_of, save_both, stem_part};
use crate::{ReportError, RunSummary};

/// One run's label and rows, for the comparison figures.
pub type RunRows<'a, M, S> = (&'a str, &'a [M], &'a [S]);

/// A scenario's figures (one set per run, one comparison of all runs) and
/// its metrics table.
pub trait ScenarioPlots: Scenario {
    fn plot_run(
        dir: &Path,
        pc: &str,
        master: &[Self::MasterRow],
        slave: &[Self::SlaveRow],
    ) -> Result<Vec<PathBuf>, ReportError>;

    fn plot_comparison(
        dir: &Path,
        runs: &[RunRows<'_, Self::MasterRow, Self::SlaveRow>],
    ) -> Result<Vec<PathBuf>, ReportError>;

    /// The table printed after `sim` and `run`, a column per run
    /// (`runs[i]` measured `metrics[i]`): the scenario's headline metrics.
    fn metrics_table(runs: &[RunSummary], metrics: &[Self::Metrics]) -> String {
        let named: Vec<_> = runs
            .iter()
            .zip(metrics)
            .map(|(r, m)| (r.pc, Self::headline(m)))
            .collect();
        crate::render_named_table(&named)
    }
}

impl ScenarioPlots for Vehicle {
    fn plot_run(
        dir: &Path,
        pc: &str,
        master: &[teleop::MasterRow],
        slave: &[teleop::SlaveRow],
    ) -> Result<Vec<PathBuf>, ReportError> {
        super::plot_run(dir, pc, master, slave)
    }

    fn plot_comparison(
        dir: &Path,
        runs: &[RunRows<'_, teleop::MasterRow, teleop::SlaveRow>],
    ) -> Result<Vec<PathBuf>, ReportError> {
        let series: Vec<(&str, &[teleop::SlaveRow])> =
            runs.iter().map(|(pc, _, s)| (*pc, *s)).collect();
        super::plot_comparison(dir, &series)
    }

    /// Beside the paper's figures (`RunSummary::vehicle`).
    fn metrics_table(runs: &[RunSummary], _: &[teleop::Metrics]) -> String {
        crate::render_metrics_table(runs)
    }
}

fn save_all(dir: &Path, figures: &[(String, LineFigure)]) -> Result<Vec<PathBuf>, ReportError> {
    std::fs::create_dir_all(dir).map_err(|e| ReportError::io(dir, e))?;
    let mut out = Vec::with_capacity(2 * figures.len());
    for (stem, fig) in figures {
        out.extend(save_both(dir, stem, fig)?);
    }
    Ok(out)
}

fn panel(title: &str, y_label: &str, lines: Vec<Line>) -> Panel {
    Panel {
        title: title.into(),
        y_label: y_label.into(),
        lines,
    }
}

/// `(t, f(master row, slave row))` for the instants both sides have a row
/// of (both step at the same rate, but a real run may have missed some).
fn paired<M, S>(
    master: &[M],
    slave: &[S],
    tm: impl Fn(&M) -> f64,
    ts: impl Fn(&S) -> f64,
    f: impl Fn(&M, &S) -> f64,
) -> Vec<(f64, f64)> {
    let (mut i, mut j) = (0, 0);
    let mut out = Vec::with_capacity(master.len().min(slave.len()));
    while i < master.len() && j < slave.len() {
        let (a, b) = (tm(&master[i]), ts(&slave[j]));
        if a == b {
            out.push((a, f(&master[i], &slave[j])));
            i += 1;
            j += 1;
        } else if a < b {
            i += 1;
        } else {
            j += 1;
        }
    }
    out
}

fn two_mass_difference(master: &[TwoMassMasterRow], slave: &[TwoMassSlaveRow]) -> Vec<(f64, f64)> {
    paired(
        master,
        slave,
        |m| m.t_s,
        |s| s.t_s,
        |m, s| m.x_master_m - s.x_slave_m,
    )
}

fn two_mass_figures(
    pc: &str,
    master: &[TwoMassMasterRow],
    slave: &[TwoMassSlaveRow],
) -> [LineFigure; 2] {
    let motion = LineFigure {
        caption: format!("Delayed PD two-mass: positions and their difference (PC {pc})"),
        grid: (2, 1),
        size_px: (1200, 900),
        panels: vec![
            panel(
                "positions",
                "position (m)",
                vec![
                    line("x_master", 0, master, |r| (r.t_s, r.x_master_m)),
                    line("x_slave", 1, slave, |r| (r.t_s, r.x_slave_m)),
                ],
            ),
            panel(
                "difference mode",
                "x_master - x_slave (m)",
                vec![line_of(
                    "x_master - x_slave",
                    2,
                    &two_mass_difference(master, slave),
                )],
            ),
        ],
    };
    let energy = LineFigure {
        caption: format!(
            "Port energies: released (out - dissipated) against the remote input heard (PC {pc})"
        ),
        grid: (2, 2),
        size_px: (1400, 900),
        panels: vec![
            panel(
                "master port",
                "energy (J)",
                vec![
                    line("out - dissipated", 0, master, |r| {
                        (r.t_s, r.e_out_j - r.e_dissipated_j)
                    }),
                    line("slave input heard", 1, master, |r| (r.t_s, r.e_remote_in_j)),
                ],
            ),
            panel(
                "slave port",
                "energy (J)",
                vec![
                    line("out - dissipated", 0, slave, |r| {
                        (r.t_s, r.e_out_j - r.e_dissipated_j)
                    }),
                    line("master input heard", 1, slave, |r| (r.t_s, r.e_remote_in_j)),
                ],
            ),
            panel(
                "master PC",
                "f_pc (N)",
                vec![line("f_pc", 3, master, |r| (r.t_s, r.f_pc_n))],
            ),
            panel(
                "slave PC",
                "f_pc (N)",
                vec![line("f_pc", 3, slave, |r| (r.t_s, r.f_pc_n))],
            ),
        ],
    };
    [motion, energy]
}

impl ScenarioPlots for TwoMassPd {
    fn plot_run(
        dir: &Path,
        pc: &str,
        master: &[TwoMassMasterRow],
        slave: &[TwoMassSlaveRow],
    ) -> Result<Vec<PathBuf>, ReportError> {
        let s = stem_part(pc);
        let [motion, energy] = two_mass_figures(pc, master, slave);
        save_all(
            dir,
            &[
                (format!("motion_{s}"), motion),
                (format!("energy_{s}"), energy),
            ],
        )
    }

    fn plot_comparison(
        dir: &Path,
        runs: &[RunRows<'_, TwoMassMasterRow, TwoMassSlaveRow>],
    ) -> Result<Vec<PathBuf>, ReportError> {
        let lines = runs
            .iter()
            .enumerate()
            .map(|(i, (pc, m, s))| line_of(&format!("PC {pc}"), i, &two_mass_difference(m, s)))
            .collect();
        let fig = LineFigure {
            caption: "Difference mode x_master - x_slave per run".into(),
            grid: (1, 1),
            size_px: (1200, 600),
            panels: vec![panel("difference mode", "x_master - x_slave (m)", lines)],
        };
        save_all(dir, &[("compare_difference".into(), fig)])
    }
}

fn wall_figures(pc: &str, master: &[WallMasterRow], slave: &[WallSlaveRow]) -> [LineFigure; 2] {
    let contact = LineFigure {
        caption: format!("Wall contact: positions and forces (PC {pc})"),
        grid: (2, 1),
        size_px: (1200, 900),
        panels: vec![
            panel(
                "positions",
                "position (m)",
                vec![
                    line("human reference", 2, master, |r| (r.t_s, r.x_ref_m)),
                    line("x_master", 0, master, |r| (r.t_s, r.x_master_m)),
                    line("x_slave", 1, slave, |r| (r.t_s, r.x_slave_m)),
                    line("slave reference x_cmd", 4, slave, |r| (r.t_s, r.x_cmd_m)),
                ],
            ),
            panel(
                "forces",
                "force (N)",
                vec![
                    line("contact force (slave)", 1, slave, |r| {
                        (r.t_s, r.f_contact_n)
                    }),
                    line("feedback rendered (master)", 0, master, |r| {
                        (r.t_s, r.f_feedback_n)
                    }),
                    line("human force", 2, master, |r| (r.t_s, r.f_human_n)),
                ],
            ),
        ],
    };
    let passivity = LineFigure {
        caption: format!("Wall contact: passivity observers and controllers (PC {pc})"),
        grid: (2, 2),
        size_px: (1400, 900),
        panels: vec![
            panel(
                "master PO",
                "po",
                vec![line("po", 0, master, |r| (r.t_s, r.po))],
            ),
            panel(
                "master PC",
                "f_pc (N)",
                vec![line("f_pc", 1, master, |r| (r.t_s, r.f_pc_n))],
            ),
            panel(
                "slave PO",
                "po",
                vec![line("po", 0, slave, |r| (r.t_s, r.po))],
            ),
            panel(
                "slave PC",
                "v_pc (m/s)",
                vec![line("v_pc", 1, slave, |r| (r.t_s, r.v_pc_m_s))],
            ),
        ],
    };
    [contact, passivity]
}

impl ScenarioPlots for WallContact {
    fn plot_run(
        dir: &Path,
        pc: &str,
        master: &[WallMasterRow],
        slave: &[WallSlaveRow],
    ) -> Result<Vec<PathBuf>, ReportError> {
        let s = stem_part(pc);
        let [contact, passivity] = wall_figures(pc, master, slave);
        save_all(
            dir,
            &[
                (format!("contact_{s}"), contact),
                (format!("passivity_{s}"), passivity),
            ],
        )
    }

    fn plot_comparison(
        dir: &Path,
        runs: &[RunRows<'_, WallMasterRow, WallSlaveRow>],
    ) -> Result<Vec<PathBuf>, ReportError> {
        let lines = runs
            .iter()
            .enumerate()
            .map(|(i, (pc, _, s))| {
                line(&format!("PC {pc}"), i, s, |r: &WallSlaveRow| {
                    (r.t_s, r.f_contact_n)
                })
            })
            .collect();
        let fig = LineFigure {
            caption: "Contact force per run".into(),
            grid: (1, 1),
            size_px: (1200, 600),
            panels: vec![panel("contact force", "force (N)", lines)],
        };
        save_all(dir, &[("compare_contact_force".into(), fig)])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_util::TempDir;

    #[test]
    fn scenario_figures_are_written_and_pair_rows_by_time() {
        let tmp = TempDir::new("scenario-plots");
        let master: Vec<TwoMassMasterRow> = (0..2000)
            .map(|i| TwoMassMasterRow {
                t_s: i as f64 * 1e-3,
                x_master_m: (i as f64 * 1e-2).sin(),
                ..TwoMassMasterRow::default()
            })
            .collect();
        // The slave misses its first row: pairing goes by time, not index.
        let slave: Vec<TwoMassSlaveRow> = (1..2000)
            .map(|i| TwoMassSlaveRow {
                t_s: i as f64 * 1e-3,
                x_slave_m: 0.5,
                ..TwoMassSlaveRow::default()
            })
            .collect();
        let d = two_mass_difference(&master, &slave);
        assert_eq!(d.len(), 1999);
        assert_eq!(d[0], (1e-3, (1e-2f64).sin() - 0.5));
        let files = TwoMassPd::plot_run(tmp.path(), "tdpa", &master, &slave).unwrap();
        assert_eq!(files.len(), 4);
        assert!(tmp.path().join("motion_tdpa.png").exists());
        let cmp = TwoMassPd::plot_comparison(tmp.path(), &[("off", &master, &slave)]).unwrap();
        assert_eq!(cmp.len(), 2);
        let wm = vec![WallMasterRow::default(); 10];
        let ws = vec![WallSlaveRow::default(); 10];
        assert_eq!(
            WallContact::plot_run(tmp.path(), "off", &wm, &ws)
                .unwrap()
                .len(),
            4
        );
        assert_eq!(
            WallContact::plot_comparison(tmp.path(), &[("off", &wm, &ws)])
                .unwrap()
                .len(),
            2
        );
    }
}
