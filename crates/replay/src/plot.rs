//! The paper's figures (Fig. 8–12 per mode, and the error comparison) from
//! a recording's rows, drawn by the same code as `telepass sim` and `run`.
//! The rows are decoded into the scenario's row types as the recording
//! streams past ([`Rows::item`]) and held thinned ([`crate::thin`]): every
//! row of a part up to 200 s at 1 kHz, past that each bucket's extremes,
//! so what is held is bounded whatever the recording's length.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use protocol::Role;
use ptdpc::PcMode;
use recording::{Ended, Item};
use report::ScenarioPlots;
use serde::de::DeserializeOwned;

use crate::ReplayError;
use crate::parts::{self, Key, Part, Route};
use crate::thin::{Thinned, numeric_fields};

/// One part's rows, tagged with their step.
type Tagged<R> = Vec<(u64, R)>;

/// Every side part's rows as the stream passed them, by rows channel.
#[derive(Debug)]
pub struct Rows<S: teleop::Scenario> {
    path: PathBuf,
    parts: BTreeMap<u16, Key>,
    master: BTreeMap<u16, Thinned<S::MasterRow>>,
    slave: BTreeMap<u16, Thinned<S::SlaveRow>>,
    /// The first message that is not JSON (or a channel naming an unknown
    /// mode), then the first row that does not decode: reported in that
    /// order.
    bad_message: Option<ReplayError>,
    bad_row: Option<ReplayError>,
}

fn push<R: DeserializeOwned>(
    to: &mut Thinned<R>,
    v: serde_json::Value,
    key: Key,
) -> Result<(), ReplayError> {
    let step = v["step"].as_u64().unwrap_or(0);
    let vals = numeric_fields(&v);
    let r = serde_json::from_value(v).map_err(|e| {
        let part = Part::new(key, &[]);
        ReplayError::Device(format!("{}: a row does not decode: {e}", part.label()))
    })?;
    to.push(step, vals, r);
    Ok(())
}

impl<S: teleop::Scenario> Rows<S> {
    pub fn new(path: &Path) -> Self {
        Rows {
            path: path.to_path_buf(),
            parts: BTreeMap::new(),
            master: BTreeMap::new(),
            slave: BTreeMap::new(),
            bad_message: None,
            bad_row: None,
        }
    }

    /// The next item of the stream.
    pub fn item(&mut self, item: Item<'_>) {
        match item {
            Item::Channel(c) => match parts::route(&self.path, c) {
                Ok(Some(Route::Rows(key))) => {
                    self.parts.insert(c.id, key);
                }
                Ok(_) => {
                    self.parts.remove(&c.id);
                }
                Err(e) => {
                    self.bad_message.get_or_insert(e);
                }
            },
            Item::Message { channel, message } => {
                let Some(&key) = self.parts.get(&channel.id) else {
                    return;
                };
                let v = match parts::parse(&self.path, message.data, &channel.topic) {
                    Ok(v) => v,
                    Err(e) => {
                        self.bad_message.get_or_insert(e);
                        return;
                    }
                };
                if self.bad_row.is_some() {
                    return;
                }
                let r = match key.1 {
                    Role::Master => push(self.master.entry(channel.id).or_default(), v, key),
                    _ => push(self.slave.entry(channel.id).or_default(), v, key),
                };
                if let Err(e) = r {
                    self.bad_row = Some(e);
                }
            }
            Item::Attachment(_) | Item::Metadata { .. } => {}
        }
    }

    /// The rows of every mode, in the order their parts' channels came:
    /// (mode, master rows, slave rows), each side's incarnations in step
    /// order (a restart continues where the dead one stopped).
    pub fn finish(mut self, read: Ended) -> Result<Vec<ModeRows<S>>, ReplayError> {
        if read.damage.is_some() {
            return Err(ReplayError::Damaged {
                path: self.path,
                read,
            });
        }
        if let Some(e) = self.bad_message.take().or(self.bad_row.take()) {
            return Err(e);
        }
        let mut modes: Vec<PcMode> = Vec::new();
        for k in self.parts.values() {
            if !modes.contains(&k.0) {
                modes.push(k.0);
            }
        }
        let mut out = Vec::new();
        for mode in modes {
            let of = |role: Role| -> Vec<u16> {
                let ids = self
                    .parts
                    .iter()
                    .filter(|(_, k)| k.0 == mode && k.1 == role);
                ids.map(|(id, _)| *id).collect()
            };
            let master = in_step_order(&mut self.master, &of(Role::Master));
            let slave = in_step_order(&mut self.slave, &of(Role::Slave));
            out.push((mode, master, slave));
        }
        Ok(out)
    }
}

/// The rows of the parts `ids` (taken out of `rows`), stably sorted by step.
fn in_step_order<R>(rows: &mut BTreeMap<u16, Thinned<R>>, ids: &[u16]) -> Vec<R> {
    let mut all: Tagged<R> = Vec::new();
    for id in ids {
        all.extend(rows.remove(id).map(Thinned::finish).unwrap_or_default());
    }
    all.sort_by_key(|(s, _)| *s);
    all.into_iter().map(|(_, r)| r).collect()
}

/// One mode's rows: (mode, master rows, slave rows).
pub type ModeRows<S> = (
    PcMode,
    Vec<<S as teleop::Scenario>::MasterRow>,
    Vec<<S as teleop::Scenario>::SlaveRow>,
);

/// Draws every mode of the recording into `out` with scenario `S`'s
/// figures (the recording's config names the scenario); returns the files.
pub fn plot<S: ScenarioPlots>(
    path: &Path,
    runs: &[ModeRows<S>],
    out: &Path,
) -> Result<Vec<PathBuf>, ReplayError> {
    let mut files = Vec::new();
    for (mode, master, slave) in runs {
        if master.is_empty() || slave.is_empty() {
            return Err(ReplayError::Recording {
                path: path.to_path_buf(),
                what: format!("mode {mode}: no master or no slave rows to plot"),
            });
        }
        files.extend(
            S::plot_run(out, mode.name(), master, slave)
                .map_err(|e| ReplayError::Report(Box::new(e), out.to_path_buf()))?,
        );
    }
    let series: Vec<report::RunRows<'_, S::MasterRow, S::SlaveRow>> = runs
        .iter()
        .map(|(m, ma, sl)| (m.name(), ma.as_slice(), sl.as_slice()))
        .collect();
    files.extend(
        S::plot_comparison(out, &series)
            .map_err(|e| ReplayError::Report(Box::new(e), out.to_path_buf()))?,
    );
    Ok(files)
}
