//! What each side process did, as a recording's channels name it: a part
//! is one incarnation of one side in one mode — its rows channel and the
//! lane it received on ([`route`]) — read as the stream passes, never
//! collected.

use std::collections::BTreeMap;
use std::ops::ControlFlow;
use std::path::Path;

use protocol::{Hop, Role};
use ptdpc::PcMode;
use recording::{CONFIG_ATTACHMENT, Channel, Item, rows_topic, sample_topic, stream};
use serde_json::Value;
use telemetry::tap::TapEnd;

use crate::ReplayError;

/// A part's identity: mode, side, incarnation.
pub type Key = (PcMode, Role, u32);

/// One sample as the side's lane received it.
#[derive(Debug, Clone)]
pub struct Received {
    pub rx_ns: u64,
    pub accepted: bool,
    pub sample: Value,
}

/// One incarnation of one side in one mode.
#[derive(Debug, Clone, PartialEq)]
pub struct Part {
    pub mode: PcMode,
    pub role: Role,
    pub incarnation: u32,
    /// From the process's `telepass.end` record, if it ended at all.
    pub incomplete: Option<String>,
}

impl Part {
    pub fn new((mode, role, incarnation): Key, ends: &[BTreeMap<String, String>]) -> Self {
        Part {
            mode,
            role,
            incarnation,
            incomplete: incomplete(ends, (mode, role, incarnation)),
        }
    }

    /// "slave (ptdpc, incarnation 0)".
    pub fn label(&self) -> String {
        format!(
            "{} ({}, incarnation {})",
            self.role, self.mode, self.incarnation
        )
    }
}

/// The hop a side receives on.
pub fn input_hop(role: Role) -> Option<Hop> {
    match role {
        Role::Master => Some(Hop::ShimToMaster),
        Role::Slave => Some(Hop::ShimToSlave),
        _ => None,
    }
}

/// What a channel carries for a replay.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Route {
    /// The part's telemetry rows.
    Rows(Key),
    /// What the part's lane received.
    Received(Key),
}

/// What channel `c` carries, if anything a replay or a plot reads. An error
/// for a channel naming a passivity mode telepass does not run.
pub fn route(path: &Path, c: &Channel) -> Result<Option<Route>, ReplayError> {
    let role = c.meta("role").and_then(Role::from_name);
    let inc = c.meta("incarnation").and_then(|i| i.parse::<u32>().ok());
    let (Some(role), Some(inc)) = (role, inc) else {
        return Ok(None);
    };
    let hop = input_hop(role);
    if let Some(name) = c.meta("mode") {
        // Every channel telepass records names a mode it runs.
        let mode = PcMode::from_name(name).ok_or_else(|| {
            bad(
                path,
                format!("channel {}: unknown passivity mode {name:?}", c.topic),
            )
        })?;
        if hop.is_some() && c.topic == rows_topic(mode, role) {
            return Ok(Some(Route::Rows((mode, role, inc))));
        }
    }
    // A lane is its part's by the incarnation's own digits, and its mode
    // is its topic's.
    let Some(hop) = hop.filter(|_| c.meta("incarnation") == Some(inc.to_string().as_str())) else {
        return Ok(None);
    };
    Ok(PcMode::ALL
        .into_iter()
        .find(|&m| c.topic == sample_topic(m, hop, TapEnd::Received))
        .map(|m| Route::Received((m, role, inc))))
}

pub(crate) fn bad(path: &Path, what: impl Into<String>) -> ReplayError {
    ReplayError::Recording {
        path: path.to_path_buf(),
        what: what.into(),
    }
}

pub(crate) fn parse(path: &Path, data: &[u8], topic: &str) -> Result<Value, ReplayError> {
    serde_json::from_slice(data)
        .map_err(|e| bad(path, format!("a message on {topic} is not JSON: {e}")))
}

/// Why the part `key` cannot be replayed exactly, from its process's
/// `telepass.end` metadata (`ends`), if it says anything was dropped.
pub fn incomplete(ends: &[BTreeMap<String, String>], (mode, role, inc): Key) -> Option<String> {
    let end = ends.iter().find(|m| {
        m.get("role").map(String::as_str) == Some(role.name())
            && m.get("mode").map(String::as_str) == Some(mode.name())
            && m.get("incarnation") == Some(&inc.to_string())
    })?;
    (end.get("complete").map(String::as_str) != Some("true")).then(|| {
        format!(
            "{} samples and {} rows were dropped while recording",
            end.get("samples_dropped").map_or("?", String::as_str),
            end.get("rows_dropped").map_or("?", String::as_str)
        )
    })
}

/// The config in the attachment `data` of the recording at `path`.
pub fn config_from(path: &Path, data: &[u8]) -> Result<config::Experiment, ReplayError> {
    let text = std::str::from_utf8(data)
        .map_err(|_| bad(path, format!("{CONFIG_ATTACHMENT} is not UTF-8")))?;
    let origin = format!("{}:{CONFIG_ATTACHMENT}", path.display());
    let base = path.parent().unwrap_or(Path::new(""));
    config::Experiment::parse(text, &origin, base).map_err(|source| ReplayError::Config {
        path: path.to_path_buf(),
        source: Box::new(source),
    })
}

/// The config the recording was made with: read up to its attachment (the
/// first record a process writes), not through the file.
pub fn read_config(path: &Path) -> Result<config::Experiment, ReplayError> {
    let mut found = None;
    let read = stream(path, |item| -> Result<_, ReplayError> {
        if let Item::Attachment(a) = item
            && a.name == CONFIG_ATTACHMENT
        {
            found = Some(config_from(path, a.data));
            return Ok(ControlFlow::Break(()));
        }
        Ok(ControlFlow::Continue(()))
    })?;
    match found {
        Some(exp) => exp,
        None if read.damage.is_some() => Err(ReplayError::Damaged {
            path: path.to_path_buf(),
            read,
        }),
        None => Err(bad(path, format!("no {CONFIG_ATTACHMENT} attachment"))),
    }
}
