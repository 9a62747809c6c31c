//! The paper's figures (Fig. 8–12 per mode, and the error comparison) from
//! a recording's rows, drawn by the same code as `telepass sim` and `run`.

use std::path::{Path, PathBuf};

use report::ScenarioPlots;
use serde::de::DeserializeOwned;

use crate::ReplayError;
use crate::parts::Part;

fn rows<R: DeserializeOwned>(parts: &[&Part]) -> Result<Vec<R>, ReplayError> {
    // Incarnations in step order (a restart continues where the dead one stopped).
    let mut all: Vec<(u64, R)> = Vec::new();
    for p in parts {
        for v in &p.rows {
            let step = v["step"].as_u64().unwrap_or(0);
            let r = serde_json::from_value(v.clone()).map_err(|e| {
                ReplayError::Device(format!("{}: a row does not decode: {e}", p.label()))
            })?;
            all.push((step, r));
        }
    }
    all.sort_by_key(|(s, _)| *s);
    Ok(all.into_iter().map(|(_, r)| r).collect())
}

/// One mode's rows: (mode, master rows, slave rows).
type ModeRows<'a, S> = (
    &'a str,
    Vec<<S as teleop::Scenario>::MasterRow>,
    Vec<<S as teleop::Scenario>::SlaveRow>,
);

/// Draws every mode of the recording into `out` with scenario `S`'s
/// figures (the recording's config names the scenario); returns the files.
pub fn plot<S: ScenarioPlots>(
    path: &Path,
    parts: &[Part],
    out: &Path,
) -> Result<Vec<PathBuf>, ReplayError> {
    let mut modes: Vec<&str> = parts.iter().map(|p| p.mode.as_str()).collect();
    modes.dedup();
    let mut files = Vec::new();
    let mut runs: Vec<ModeRows<'_, S>> = Vec::new();
    for mode in modes {
        let of = |role: protocol::Role| -> Vec<&Part> {
            parts
                .iter()
                .filter(|p| p.mode == mode && p.role == role)
                .collect()
        };
        let master: Vec<S::MasterRow> = rows(&of(protocol::Role::Master))?;
        let slave: Vec<S::SlaveRow> = rows(&of(protocol::Role::Slave))?;
        if master.is_empty() || slave.is_empty() {
            return Err(ReplayError::Recording {
                path: path.to_path_buf(),
                what: format!("mode {mode}: no master or no slave rows to plot"),
            });
        }
        files.extend(
            S::plot_run(out, mode, &master, &slave)
                .map_err(|e| ReplayError::Report(Box::new(e), out.to_path_buf()))?,
        );
        runs.push((mode, master, slave));
    }
    let series: Vec<report::RunRows<'_, S::MasterRow, S::SlaveRow>> = runs
        .iter()
        .map(|(m, ma, sl)| (*m, ma.as_slice(), sl.as_slice()))
        .collect();
    files.extend(
        S::plot_comparison(out, &series)
            .map_err(|e| ReplayError::Report(Box::new(e), out.to_path_buf()))?,
    );
    Ok(files)
}
