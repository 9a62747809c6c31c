//! Recordings back through the simulator.
//!
//! - [`replay`]: every side process of a recording re-run through the
//!   simulator's device, fed the samples its lane actually received at the
//!   moments it received them (the link as it happened, not its model),
//!   every telemetry row compared bit for bit ([`rerun`]).
//! - [`plot`]: the paper's figures from a recording's rows.
//!
//! [`parts`] cuts a recording into what each process did.

mod error;
pub mod parts;
pub mod plot;
pub mod rerun;

use std::path::Path;

pub use error::ReplayError;
pub use parts::Part;
pub use rerun::{Divergence, PartResult};

use record::recording::Recording;

/// A replay's outcome, part by part.
#[derive(Debug, Clone)]
pub struct ReplayReport {
    pub parts: Vec<PartResult>,
    /// The recording's damage (a killed process, a cut file), if any: the
    /// replay covers what was readable.
    pub damage: Option<String>,
}

impl ReplayReport {
    pub fn first_divergence(&self) -> Option<&PartResult> {
        self.parts.iter().find(|p| p.divergence.is_some())
    }

    /// Rows compared for `role`, over every mode and incarnation.
    pub fn rows(&self, role: protocol::Role) -> usize {
        self.parts
            .iter()
            .filter(|p| p.part.role == role)
            .map(|p| p.rows)
            .sum()
    }

    /// The one-line verdict: "replay matches: N master rows, M slave rows",
    /// or where it first diverged.
    pub fn verdict(&self) -> String {
        use protocol::Role;
        match self.first_divergence() {
            None => format!(
                "replay matches: {} master rows, {} slave rows",
                self.rows(Role::Master),
                self.rows(Role::Slave)
            ),
            Some(p) => {
                let d = p.divergence.as_ref().map_or_else(String::new, |d| {
                    let fields: Vec<String> = d
                        .fields
                        .iter()
                        .map(|(f, a, b)| format!("{f}: recorded {a}, replayed {b}"))
                        .collect();
                    format!(
                        "row {} (step {}, t_s {:.3}): {}",
                        d.row,
                        d.step,
                        d.t_s,
                        fields.join("; ")
                    )
                });
                format!("replay diverges: {} {d}", p.part.label())
            }
        }
    }
}

/// Reads `path` and replays every side part in it.
pub fn replay(path: &Path) -> Result<ReplayReport, ReplayError> {
    let rec = record::recording::read(path)?;
    replay_recording(&rec)
}

/// Replays a recording already read.
pub fn replay_recording(rec: &Recording) -> Result<ReplayReport, ReplayError> {
    let exp = parts::config(rec)?;
    let parts = parts::parts(rec)?;
    if parts.is_empty() {
        return Err(ReplayError::Recording {
            path: rec.path.clone(),
            what: format!("no master or slave rows to replay ({})", rec.describe()),
        });
    }
    if let Some(p) = parts.iter().find(|p| p.incomplete.is_some()) {
        return Err(ReplayError::Recording {
            path: rec.path.clone(),
            what: format!(
                "{} cannot be replayed exactly: {}",
                p.label(),
                p.incomplete.as_deref().unwrap_or_default()
            ),
        });
    }
    let mut out = Vec::new();
    for p in &parts {
        out.push(rerun::replay_part(&exp, p)?);
    }
    Ok(ReplayReport {
        parts: out,
        damage: rec.damage.clone(),
    })
}

/// `telepass plot`: the figures of every mode in the recording into `out`,
/// drawn as scenario `S` (the one its config names: [`parts::config`]).
pub fn plot_file<S: report::ScenarioPlots>(
    path: &Path,
    out: &Path,
) -> Result<Vec<std::path::PathBuf>, ReplayError> {
    let rec = record::recording::read(path)?;
    let parts = parts::parts(&rec)?;
    plot::plot::<S>(path, &parts, out)
}
