//! Recordings back through the simulator.
//!
//! - [`replay`]: every side process of a recording re-run through the
//!   simulator's device, fed the samples its lane actually received at the
//!   moments it received them (the link as it happened, not its model),
//!   every telemetry row compared bit for bit ([`rerun`]).
//! - [`plot_file`]: the paper's figures from a recording's rows.
//!
//! Both read the recording once, as a stream ([`recording::stream`]):
//! [`parts`] says which part each channel belongs to, [`feed`] hands each
//! message to its part's window ([`lane`]) as it passes, so what is held is
//! a window of rows and samples, not the file (plot holds the decoded rows
//! its figures are drawn from, thinned past 200 s a part: [`thin`]).

mod error;
pub mod feed;
pub mod lane;
pub mod parts;
pub mod plot;
pub mod recorded;
pub mod rerun;
pub mod thin;

use std::ops::ControlFlow;
use std::path::Path;

pub use error::ReplayError;
pub use parts::Part;
pub use rerun::{Divergence, PartResult};

use recording::{Ended, stream};

/// A replay's outcome, part by part.
#[derive(Debug, Clone)]
pub struct ReplayReport {
    pub parts: Vec<PartResult>,
    /// What the stream read; its damage (a killed process, a cut file), if
    /// any: the replay covers what was readable.
    pub read: Ended,
    /// The most rows and samples held at once, waiting for their inputs
    /// (the window; it does not grow with the recording's length).
    pub held_peak: usize,
}

impl ReplayReport {
    /// This report, or [`ReplayError::Damaged`] if the recording is:
    /// exactness is not claimed for part of a run.
    pub fn whole(self, path: &Path) -> Result<Self, ReplayError> {
        if self.read.damage.is_some() {
            return Err(ReplayError::Damaged {
                path: path.to_path_buf(),
                read: self.read,
            });
        }
        Ok(self)
    }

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

/// Streams `path` once and replays every side part in it. A damaged file
/// gives the report of what was readable ([`ReplayReport::whole`] refuses
/// it), or [`ReplayError::Damaged`] if that much could not be replayed.
pub fn replay(path: &Path) -> Result<ReplayReport, ReplayError> {
    let mut feed = feed::Feed::new(path);
    let read = stream(path, |item| -> Result<_, ReplayError> {
        feed.item(item);
        Ok(ControlFlow::Continue(()))
    })?;
    feed.finish(read)
}

/// `telepass plot`: the figures of every mode in the recording into `out`,
/// drawn as scenario `S` (the one its config names: [`parts::read_config`]).
/// A damaged recording is refused before anything is drawn.
pub fn plot_file<S: report::ScenarioPlots>(
    path: &Path,
    out: &Path,
) -> Result<Vec<std::path::PathBuf>, ReplayError> {
    let mut rows = plot::Rows::<S>::new(path);
    let read = stream(path, |item| -> Result<_, ReplayError> {
        rows.item(item);
        Ok(ControlFlow::Continue(()))
    })?;
    plot::plot::<S>(path, &rows.finish(read)?, out)
}
