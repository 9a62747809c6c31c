//! A recording cut into what each side process did: its rows in step order
//! and what its receiving lane saw, in the order the lane saw it.

use std::path::Path;

use protocol::{Hop, Role};
use record::recording::{CONFIG_ATTACHMENT, META_END, Recording, rows_topic, sample_topic};
use record::tap::TapEnd;
use serde_json::Value;

use crate::ReplayError;

/// One sample as the side's lane received it.
#[derive(Debug, Clone)]
pub struct Received {
    pub rx_ns: u64,
    pub accepted: bool,
    pub sample: Value,
}

/// One incarnation of one side in one mode.
#[derive(Debug, Clone)]
pub struct Part {
    pub mode: String,
    pub role: Role,
    pub incarnation: u32,
    pub rows: Vec<Value>,
    pub received: Vec<Received>,
    /// From the process's `telepass.end` record, if it ended at all.
    pub incomplete: Option<String>,
}

impl Part {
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

fn bad(path: &Path, what: impl Into<String>) -> ReplayError {
    ReplayError::Recording {
        path: path.to_path_buf(),
        what: what.into(),
    }
}

fn parse(path: &Path, data: &[u8], topic: &str) -> Result<Value, ReplayError> {
    serde_json::from_slice(data)
        .map_err(|e| bad(path, format!("a message on {topic} is not JSON: {e}")))
}

/// The config the recording was made with.
pub fn config(rec: &Recording) -> Result<config::Experiment, ReplayError> {
    let a = rec
        .attachment(CONFIG_ATTACHMENT)
        .ok_or_else(|| bad(&rec.path, format!("no {CONFIG_ATTACHMENT} attachment")))?;
    let text = std::str::from_utf8(&a.data)
        .map_err(|_| bad(&rec.path, format!("{CONFIG_ATTACHMENT} is not UTF-8")))?;
    let origin = format!("{}:{CONFIG_ATTACHMENT}", rec.path.display());
    let base = rec.path.parent().unwrap_or(Path::new(""));
    config::Experiment::parse(text, &origin, base).map_err(|source| ReplayError::Config {
        path: rec.path.clone(),
        source: Box::new(source),
    })
}

/// Every side part of the recording, in the order their rows channels
/// appear.
pub fn parts(rec: &Recording) -> Result<Vec<Part>, ReplayError> {
    let mut out = Vec::new();
    for c in rec.channels.values() {
        let (Some(role), Some(mode), Some(inc)) = (
            c.meta("role").and_then(Role::from_name),
            c.meta("mode"),
            c.meta("incarnation").and_then(|i| i.parse::<u32>().ok()),
        ) else {
            continue;
        };
        let Some(hop) = input_hop(role) else {
            continue;
        };
        if c.topic != rows_topic(mode, role) {
            continue;
        }
        let rows = rec
            .messages
            .iter()
            .filter(|m| m.channel == c.id)
            .map(|m| parse(&rec.path, &m.data, &c.topic))
            .collect::<Result<Vec<_>, _>>()?;
        let rx_topic = sample_topic(mode, hop, TapEnd::Received);
        let mine = |id: u16| {
            rec.channel(id).is_some_and(|rc| {
                rc.topic == rx_topic
                    && rc.meta("role") == Some(role.name())
                    && rc.meta("incarnation") == Some(inc.to_string().as_str())
            })
        };
        let mut received = Vec::new();
        for m in rec.messages.iter().filter(|m| mine(m.channel)) {
            let v = parse(&rec.path, &m.data, &rx_topic)?;
            received.push(Received {
                rx_ns: v["rx_ns"].as_u64().unwrap_or(m.log_time),
                accepted: v["accepted"].as_bool().unwrap_or(false),
                sample: v,
            });
        }
        let end = rec.metadata_named(META_END).find(|m| {
            m.get("role").map(String::as_str) == Some(role.name())
                && m.get("mode").map(String::as_str) == Some(mode)
                && m.get("incarnation") == Some(&inc.to_string())
        });
        let incomplete = end.and_then(|m| {
            (m.get("complete").map(String::as_str) != Some("true")).then(|| {
                format!(
                    "{} samples and {} rows were dropped while recording",
                    m.get("samples_dropped").map_or("?", String::as_str),
                    m.get("rows_dropped").map_or("?", String::as_str)
                )
            })
        });
        out.push(Part {
            mode: mode.to_string(),
            role,
            incarnation: inc,
            rows,
            received,
            incomplete,
        });
    }
    Ok(out)
}
