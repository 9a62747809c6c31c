//! `telepass replay` in one pass over a recording: each message goes to the
//! part it belongs to as the stream passes it, and each part re-runs its
//! rows as soon as their inputs are known ([`Lane`]). Nothing is collected
//! first; what is decided at the end (a missing config, a part that
//! dropped samples while recording, damage) is reported in the same order
//! of precedence as when the file was read whole.

use std::collections::{BTreeMap, HashMap};
use std::path::Path;

use recording::{CONFIG_ATTACHMENT, Ended, Item, META_END};

use crate::lane::Lane;
use crate::parts::{self, Key, Part, Received, Route, bad};
use crate::rerun::{self, PartResult};
use crate::{ReplayError, ReplayReport};

/// One part's lane, and a message of it that did not decode.
#[derive(Debug, Default)]
struct Slot {
    lane: Lane,
    /// Its rows channel (a part has one).
    rows_channel: Option<u16>,
    bad_message: Option<ReplayError>,
}

/// The replay of one recording while it streams.
#[derive(Debug)]
pub struct Feed<'p> {
    path: &'p Path,
    /// From the first `config.toml` attachment.
    exp: Option<Result<config::Experiment, ReplayError>>,
    routes: HashMap<u16, Route>,
    slots: HashMap<Key, Slot>,
    /// The parts by their rows channel: the order they are reported in.
    parts: BTreeMap<u16, Key>,
    ends: Vec<BTreeMap<String, String>>,
    /// A channel naming an unknown mode, or a part with two rows channels.
    channel_error: Option<ReplayError>,
    held: usize,
    held_peak: usize,
}

impl<'p> Feed<'p> {
    pub fn new(path: &'p Path) -> Self {
        Feed {
            path,
            exp: None,
            routes: HashMap::new(),
            slots: HashMap::new(),
            parts: BTreeMap::new(),
            ends: Vec::new(),
            channel_error: None,
            held: 0,
            held_peak: 0,
        }
    }

    /// The next item of the stream.
    pub fn item(&mut self, item: Item<'_>) {
        match item {
            Item::Channel(c) => match parts::route(self.path, c) {
                Ok(Some(route)) => self.channel(c.id, route),
                Ok(None) => {
                    self.routes.remove(&c.id);
                }
                Err(e) => {
                    self.channel_error.get_or_insert(e);
                }
            },
            Item::Message { channel, message } => {
                let Some(&route) = self.routes.get(&channel.id) else {
                    return;
                };
                let (Route::Rows(key) | Route::Received(key)) = route;
                let parsed = parts::parse(self.path, message.data, &channel.topic);
                let Some(slot) = self.slots.get_mut(&key) else {
                    return;
                };
                let before = slot.lane.held();
                match (parsed, route) {
                    (Err(e), _) => {
                        // Its rows cannot be matched any more; the report
                        // gives this error first.
                        slot.lane.halt(Err(ReplayError::Device(e.to_string())));
                        slot.bad_message.get_or_insert(e);
                    }
                    (Ok(v), Route::Rows(_)) => slot.lane.row(v),
                    (Ok(v), Route::Received(_)) => slot.lane.sample(Received {
                        rx_ns: v["rx_ns"].as_u64().unwrap_or(message.log_time),
                        accepted: v["accepted"].as_bool().unwrap_or(false),
                        sample: v,
                    }),
                }
                self.held = self.held + slot.lane.held() - before;
                self.held_peak = self.held_peak.max(self.held);
            }
            Item::Attachment(a) if a.name == CONFIG_ATTACHMENT && self.exp.is_none() => {
                self.exp = Some(parts::config_from(self.path, a.data));
                let keys: Vec<Key> = self.parts.values().copied().collect();
                for key in keys {
                    self.start(key);
                }
            }
            Item::Attachment(_) => {}
            Item::Metadata { name, metadata } => {
                if name == META_END {
                    self.ends.push(metadata);
                }
            }
        }
    }

    fn channel(&mut self, id: u16, route: Route) {
        self.routes.insert(id, route);
        let Route::Rows(key) = route else {
            let (Route::Rows(key) | Route::Received(key)) = route;
            self.slots.entry(key).or_default();
            return;
        };
        let slot = self.slots.entry(key).or_default();
        match slot.rows_channel {
            Some(other) if other != id => {
                let part = Part::new(key, &[]);
                self.channel_error.get_or_insert(bad(
                    self.path,
                    format!("{} has two rows channels", part.label()),
                ));
            }
            _ => {
                slot.rows_channel = Some(id);
                self.parts.insert(id, key);
                self.start(key);
            }
        }
    }

    /// Gives part `key` its device, once the config is known.
    fn start(&mut self, key: Key) {
        let (Some(exp), Some(slot)) = (&self.exp, self.slots.get_mut(&key)) else {
            return;
        };
        let part = Part::new(key, &[]);
        let runner = match exp {
            Ok(exp) => rerun::runner(exp, &part),
            // Nothing can run: hold nothing (the report gives the config's error).
            Err(e) => Err(ReplayError::Device(e.to_string())),
        };
        let before = slot.lane.held();
        slot.lane.start(runner, part.label());
        self.held = self.held + slot.lane.held() - before;
    }

    /// The stream ended (`read` says how): the rows left run, and the
    /// report or the first reason there is none.
    pub fn finish(mut self, read: Ended) -> Result<ReplayReport, ReplayError> {
        for slot in self.slots.values_mut() {
            slot.lane.close();
        }
        let path = self.path.to_path_buf();
        let damaged = read.damage.is_some();
        match self.report(read.clone()) {
            // A damaged file's errors are the damage's.
            Err(_) if damaged => Err(ReplayError::Damaged { path, read }),
            r => r,
        }
    }

    fn report(mut self, read: Ended) -> Result<ReplayReport, ReplayError> {
        match self.exp.take() {
            None => return Err(bad(self.path, format!("no {CONFIG_ATTACHMENT} attachment"))),
            Some(Err(e)) => return Err(e),
            Some(Ok(_)) => {}
        }
        if let Some(e) = self.channel_error.take() {
            return Err(e);
        }
        let mut slots = Vec::new();
        for key in self.parts.values() {
            let Some(slot) = self.slots.remove(key) else {
                continue;
            };
            if let Some(e) = slot.bad_message {
                return Err(e);
            }
            slots.push((Part::new(*key, &self.ends), slot.lane));
        }
        if slots.is_empty() {
            return Err(bad(
                self.path,
                format!("no master or slave rows to replay ({})", read.describe()),
            ));
        }
        if let Some((p, _)) = slots.iter().find(|(p, _)| p.incomplete.is_some()) {
            return Err(bad(
                self.path,
                format!(
                    "{} cannot be replayed exactly: {}",
                    p.label(),
                    p.incomplete.as_deref().unwrap_or_default()
                ),
            ));
        }
        let mut parts = Vec::new();
        for (part, lane) in slots {
            let (rows, divergence) = lane.outcome()?;
            parts.push(PartResult {
                part,
                rows,
                divergence,
            });
        }
        Ok(ReplayReport {
            parts,
            read,
            held_peak: self.held_peak,
        })
    }
}
