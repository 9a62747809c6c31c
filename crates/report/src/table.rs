//! The metrics table printed after a run: our runs side by side with the
//! figures the paper reports for its "turns at speed" test (Fig. 9, 12).

use ptdpc::PcMode;

use crate::RunSummary;
use crate::summary::{ChannelEnergy, VehicleSummary};

const NAN_VEHICLE: VehicleSummary = VehicleSummary {
    human_effort_nms: f64::NAN,
    iae_command_rad_s: f64::NAN,
    iae_command_without_pc_rad_s: f64::NAN,
    iae_actual_rad_s: f64::NAN,
    channel_energy_j: ChannelEnergy {
        master_port_in_j: f64::NAN,
        slave_port_out_j: f64::NAN,
        master_pc_dissipated_j: f64::NAN,
        slave_pc_dissipated_j: f64::NAN,
        net_channel_j: f64::NAN,
    },
};

/// A run's vehicle figures, NaN for a run of another scenario.
fn vehicle(r: &RunSummary) -> VehicleSummary {
    r.vehicle.unwrap_or(NAN_VEHICLE)
}

/// The paper's value for a metric without ("off") and with ("on") PTDPC.
#[derive(Clone, Copy)]
struct Paper {
    off: Option<f64>,
    on: Option<f64>,
}

const NO_PAPER: Paper = Paper {
    off: None,
    on: None,
};

struct Metric {
    name: &'static str,
    value: fn(&RunSummary) -> f64,
    paper: Paper,
}

const METRICS: &[Metric] = &[
    Metric {
        name: "human effort (Nms)",
        value: |r| vehicle(r).human_effort_nms,
        paper: Paper {
            off: Some(3.45),
            on: Some(2.96),
        },
    },
    Metric {
        name: "IAE command |x_sc-x_d| (rad s)",
        value: |r| vehicle(r).iae_command_rad_s,
        paper: Paper {
            off: Some(0.04975),
            on: Some(0.0417),
        },
    },
    Metric {
        name: "IAE command without PC (rad s)",
        value: |r| vehicle(r).iae_command_without_pc_rad_s,
        // The paper gives this for the run with PC only.
        paper: Paper {
            off: None,
            on: Some(0.04655),
        },
    },
    Metric {
        name: "IAE actual |x_a-x_d| (rad s)",
        value: |r| vehicle(r).iae_actual_rad_s,
        paper: NO_PAPER,
    },
    Metric {
        name: "energy master port in (J)",
        value: |r| vehicle(r).channel_energy_j.master_port_in_j,
        paper: NO_PAPER,
    },
    Metric {
        name: "energy slave port out (J)",
        value: |r| vehicle(r).channel_energy_j.slave_port_out_j,
        paper: NO_PAPER,
    },
    Metric {
        name: "energy master PC dissipated (J)",
        value: |r| vehicle(r).channel_energy_j.master_pc_dissipated_j,
        paper: NO_PAPER,
    },
    Metric {
        name: "energy slave PC dissipated (J)",
        value: |r| vehicle(r).channel_energy_j.slave_pc_dissipated_j,
        paper: NO_PAPER,
    },
    Metric {
        name: "energy net channel (J)",
        value: |r| vehicle(r).channel_energy_j.net_channel_j,
        paper: NO_PAPER,
    },
];

const DASH: &str = "—";

/// Four significant digits; scientific outside [1e-3, 1e5).
fn fmt_ours(v: f64) -> String {
    if v.is_nan() {
        return "NaN".into();
    }
    if v.is_infinite() {
        return if v > 0.0 { "inf" } else { "-inf" }.into();
    }
    let a = v.abs();
    if a != 0.0 && !(1e-3..1e5).contains(&a) {
        return format!("{v:.3e}");
    }
    // Digits after the point for 4 significant ones: 1.234, 12.34, 0.01234.
    let int_digits = if a == 0.0 {
        1
    } else {
        a.log10().floor() as i32 + 1
    };
    let decimals = (4 - int_digits).max(0) as usize;
    format!("{v:.decimals$}")
}

fn fmt_ratio(num: f64, den: f64) -> String {
    let r = num / den;
    if den == 0.0 || !r.is_finite() {
        DASH.into()
    } else {
        format!("{r:.3}")
    }
}

fn opt(v: Option<f64>) -> String {
    v.map_or_else(|| DASH.into(), |v| v.to_string())
}

/// One plain-text table: a row per metric, a column per run, then our
/// ratio of each run to the "off" run (when there is one) beside the
/// paper's off / on figures and their ratio. "—" marks a figure the paper
/// does not give or a ratio that cannot be formed.
pub fn render_metrics_table(runs: &[RunSummary]) -> String {
    let off = runs.iter().find(|r| r.pc == PcMode::Off);
    let others: Vec<&RunSummary> = runs.iter().filter(|r| r.pc != PcMode::Off).collect();

    let mut header = vec!["metric".to_owned()];
    header.extend(runs.iter().map(|r| r.pc.to_string()));
    if off.is_some() {
        header.extend(others.iter().map(|r| format!("{}/off", r.pc)));
    }
    header.extend(["paper off", "paper on", "paper on/off"].map(String::from));

    let mut rows = vec![header];
    for m in METRICS {
        let mut row = vec![m.name.to_owned()];
        row.extend(runs.iter().map(|r| fmt_ours((m.value)(r))));
        if let Some(off) = off {
            let den = (m.value)(off);
            row.extend(others.iter().map(|r| fmt_ratio((m.value)(r), den)));
        }
        row.push(opt(m.paper.off));
        row.push(opt(m.paper.on));
        row.push(match (m.paper.on, m.paper.off) {
            (Some(on), Some(off)) => fmt_ratio(on, off),
            _ => DASH.into(),
        });
        rows.push(row);
    }
    layout(&rows)
}

/// A scenario's own metrics, one row per `(label, value)` of each run
/// (every run lists the same labels in the same order), a column per run,
/// then each run's ratio to the "off" run when there is one.
pub fn render_named_table(runs: &[(PcMode, Vec<(&str, f64)>)]) -> String {
    let off = runs.iter().find(|(pc, _)| *pc == PcMode::Off);
    let others: Vec<&(PcMode, Vec<(&str, f64)>)> =
        runs.iter().filter(|(pc, _)| *pc != PcMode::Off).collect();
    let mut header = vec!["metric".to_owned()];
    header.extend(runs.iter().map(|(pc, _)| pc.to_string()));
    if off.is_some() {
        header.extend(others.iter().map(|(pc, _)| format!("{pc}/off")));
    }
    let mut rows = vec![header];
    let labels: Vec<&str> = runs
        .first()
        .map(|(_, m)| m.iter().map(|(l, _)| *l).collect())
        .unwrap_or_default();
    for (i, label) in labels.iter().enumerate() {
        let value = |m: &Vec<(&str, f64)>| m.get(i).map_or(f64::NAN, |(_, v)| *v);
        let mut row = vec![(*label).to_owned()];
        row.extend(runs.iter().map(|(_, m)| fmt_ours(value(m))));
        if let Some((_, off)) = off {
            let den = value(off);
            // Ratios here span many decades (a diverged run against a
            // settled one): four significant digits, not three decimals.
            row.extend(others.iter().map(|(_, m)| {
                let r = value(m) / den;
                if den == 0.0 || !r.is_finite() {
                    DASH.into()
                } else {
                    fmt_ours(r)
                }
            }));
        }
        rows.push(row);
    }
    layout(&rows)
}

/// Pad to columns: the first left-aligned, the rest right-aligned, with a
/// rule under the header. Widths count chars, since "—" is one column.
fn layout(rows: &[Vec<String>]) -> String {
    let cols = rows.iter().map(Vec::len).max().unwrap_or(0);
    let width = |c: usize| {
        rows.iter()
            .filter_map(|r| r.get(c))
            .map(|s| s.chars().count())
            .max()
            .unwrap_or(0)
    };
    let widths: Vec<usize> = (0..cols).map(width).collect();
    let mut out = String::new();
    for (i, row) in rows.iter().enumerate() {
        let mut line = String::new();
        for (c, cell) in row.iter().enumerate() {
            let pad = widths[c].saturating_sub(cell.chars().count());
            if c == 0 {
                line.push_str(cell);
                line.push_str(&" ".repeat(pad));
            } else {
                line.push_str("  ");
                line.push_str(&" ".repeat(pad));
                line.push_str(cell);
            }
        }
        out.push_str(line.trim_end());
        out.push('\n');
        if i == 0 {
            let total = widths.iter().sum::<usize>() + 2 * cols.saturating_sub(1);
            out.push_str(&"-".repeat(total));
            out.push('\n');
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::summary::sample_run;

    fn cells(line: &str) -> Vec<&str> {
        // Columns are separated by at least two spaces; names contain single ones.
        line.split("  ")
            .map(str::trim)
            .filter(|s| !s.is_empty())
            .collect()
    }

    #[test]
    fn table_has_paper_figures_and_our_ratios() {
        let runs = [sample_run("off", 4.0, 0.05), sample_run("ptdpc", 3.0, 0.04)];
        let t = render_metrics_table(&runs);
        let lines: Vec<&str> = t.lines().collect();
        assert_eq!(
            cells(lines[0]),
            [
                "metric",
                "off",
                "ptdpc",
                "ptdpc/off",
                "paper off",
                "paper on",
                "paper on/off"
            ]
        );
        assert!(lines[1].chars().all(|c| c == '-'));
        let effort = lines
            .iter()
            .find(|l| l.starts_with("human effort"))
            .unwrap();
        assert_eq!(
            cells(effort),
            [
                "human effort (Nms)",
                "4.000",
                "3.000",
                "0.750",
                "3.45",
                "2.96",
                "0.858"
            ]
        );
        let iae = lines
            .iter()
            .find(|l| l.starts_with("IAE command |"))
            .unwrap();
        assert_eq!(
            cells(iae)[1..],
            ["0.05000", "0.04000", "0.800", "0.04975", "0.0417", "0.838"]
        );
        let wo = lines
            .iter()
            .find(|l| l.starts_with("IAE command without"))
            .unwrap();
        assert_eq!(cells(wo)[4..], [DASH, "0.04655", DASH]);
        let actual = lines.iter().find(|l| l.starts_with("IAE actual")).unwrap();
        assert_eq!(cells(actual)[4..], [DASH, DASH, DASH]);
        assert!(t.contains("energy net channel (J)"));
    }

    #[test]
    fn columns_are_aligned() {
        let runs = [
            sample_run("off", 3.45, 0.05),
            sample_run("ptdpc", 2.9, 0.041),
            sample_run("tdpa", 123456.0, 1e-7),
        ];
        let t = render_metrics_table(&runs);
        let lines: Vec<&str> = t.lines().collect();
        // Right-aligned columns: every row ends at the same char column.
        let len = lines[0].chars().count();
        assert!(lines.iter().all(|l| l.chars().count() == len), "{t}");
        assert!(t.contains("1.235e5"), "{t}");
        assert!(t.contains("tdpa/off"));
    }

    #[test]
    fn without_an_off_run_no_ratio_columns_and_zero_denominators_dash() {
        let t = render_metrics_table(&[sample_run("ptdpc", 3.0, 0.04)]);
        assert!(!t.contains("/off  "), "{t}");
        let mut off = sample_run("off", 0.0, 0.05);
        if let Some(v) = off.vehicle.as_mut() {
            v.human_effort_nms = 0.0;
        }
        let t = render_metrics_table(&[off, sample_run("tdpa", 1.0, 0.05)]);
        let effort = t.lines().find(|l| l.starts_with("human effort")).unwrap();
        assert_eq!(cells(effort)[3], DASH);
    }

    #[test]
    fn named_table_lists_each_metric_with_ratios_to_off() {
        let t = render_named_table(&[
            (PcMode::Off, vec![("growth", 2.0), ("energy (J)", 1.0)]),
            (PcMode::Tdpa, vec![("growth", 0.5), ("energy (J)", 0.0)]),
        ]);
        let lines: Vec<&str> = t.lines().collect();
        assert_eq!(cells(lines[0]), ["metric", "off", "tdpa", "tdpa/off"]);
        assert_eq!(cells(lines[2]), ["growth", "2.000", "0.5000", "0.2500"]);
        assert_eq!(cells(lines[3]), ["energy (J)", "1.000", "0.000", "0.000"]);
        // A run of another scenario shows NaN in the vehicle's table.
        let mut other = sample_run("off", 1.0, 1.0);
        other.vehicle = None;
        assert!(render_metrics_table(&[other]).contains("NaN"));
    }

    #[test]
    fn number_format() {
        assert_eq!(fmt_ours(0.0), "0.000");
        assert_eq!(fmt_ours(12.3456), "12.35");
        assert_eq!(fmt_ours(-0.0417), "-0.04170");
        assert_eq!(fmt_ours(f64::NAN), "NaN");
        assert_eq!(fmt_ours(2.5e-5), "2.500e-5");
    }
}
