//! Writing one process's recording (in its writer thread, never the loop).

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use mcap::records::{MessageHeader, Metadata};
use mcap::{Attachment, WriteOptions, Writer};
use protocol::{Hop, Role, StatsSample};
use serde::Serialize;
use serde_json::Value;

use super::{CHUNK_S, CONFIG_ATTACHMENT, META_END, META_PROCESS};
use crate::RecordingError;
use crate::channels::{self, rows_topic, sample_topic, stats_topic};
use telemetry::tap::{SampleEvent, TapEnd, TapRx};

/// Who writes a recording, and the run it belongs to.
#[derive(Debug, Clone)]
pub struct RecordingMeta {
    pub role: Role,
    pub incarnation: u32,
    pub mode: ptdpc::PcMode,
    pub namespace: String,
    /// The resolved config (TOML), attached as `config.toml`.
    pub config_toml: String,
}

/// An open recording. Errors after creation are kept (the first one) and
/// end the recording; they never stop the process.
pub struct Recorder {
    path: PathBuf,
    w: Option<Writer<BufWriter<File>>>,
    meta: RecordingMeta,
    schemas: HashMap<String, u16>,
    channels: HashMap<String, u16>,
    sequence: HashMap<u16, u32>,
    messages: u64,
    last_chunk_ns: u64,
    error: Option<String>,
}

impl std::fmt::Debug for Recorder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Recorder")
            .field("path", &self.path)
            .field("messages", &self.messages)
            .finish_non_exhaustive()
    }
}

fn mcap_err(path: &Path, e: impl std::fmt::Display) -> RecordingError {
    RecordingError::Recording {
        path: path.to_path_buf(),
        reason: e.to_string(),
    }
}

impl Recorder {
    /// Creates `path` (its folder too), writes the header, the config
    /// attachment and the `telepass.process` metadata.
    pub fn create(path: &Path, meta: RecordingMeta) -> Result<Self, RecordingError> {
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|e| RecordingError::io(dir, e))?;
        }
        let file = File::create(path).map_err(|e| RecordingError::io(path, e))?;
        // Chunks are built in memory and written whole (no seeking back
        // into a chunk on disk), and only where the writer closes them: a
        // crash leaves whole chunks, each ending after the samples its rows
        // used.
        let mut w = WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .disable_seeking(true)
            .chunk_size(None)
            .profile("")
            .library(concat!("telepass ", env!("CARGO_PKG_VERSION")))
            .create(BufWriter::new(file))
            .map_err(|e| mcap_err(path, e))?;
        w.attach(&Attachment {
            log_time: rt::now_ns(),
            create_time: rt::now_ns(),
            name: CONFIG_ATTACHMENT.into(),
            media_type: "application/toml".into(),
            data: std::borrow::Cow::Borrowed(meta.config_toml.as_bytes()),
        })
        .map_err(|e| mcap_err(path, e))?;
        let m: BTreeMap<String, String> = [
            ("role", meta.role.name().to_string()),
            ("incarnation", meta.incarnation.to_string()),
            ("mode", meta.mode.name().to_string()),
            ("namespace", meta.namespace.clone()),
            ("pid", std::process::id().to_string()),
            ("version", env!("CARGO_PKG_VERSION").to_string()),
        ]
        .into_iter()
        .map(|(k, v)| (k.to_string(), v))
        .collect();
        w.write_metadata(&Metadata {
            name: META_PROCESS.into(),
            metadata: m,
        })
        .map_err(|e| mcap_err(path, e))?;
        // The header and the attachment reach the disk now.
        w.flush().map_err(|e| mcap_err(path, e))?;
        Ok(Self {
            path: path.to_path_buf(),
            w: Some(w),
            meta,
            schemas: HashMap::new(),
            channels: HashMap::new(),
            sequence: HashMap::new(),
            messages: 0,
            last_chunk_ns: rt::now_ns(),
            error: None,
        })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    pub fn messages(&self) -> u64 {
        self.messages
    }

    /// The first error, if recording stopped on one.
    pub fn error(&self) -> Option<&str> {
        self.error.as_deref()
    }

    fn fail(&mut self, e: impl std::fmt::Display) {
        if self.error.is_none() {
            self.error = Some(format!("{}: {e}", self.path.display()));
        }
        // Nothing more is written: a recording with a hole is not one.
        self.w = None;
    }

    fn schema(&mut self, name: &str, schema: impl FnOnce() -> Value) -> Option<u16> {
        if let Some(id) = self.schemas.get(name) {
            return Some(*id);
        }
        let data = serde_json::to_vec(&schema()).unwrap_or_default();
        let r = self.w.as_mut()?.add_schema(name, "jsonschema", &data);
        match r {
            Ok(id) => {
                self.schemas.insert(name.to_string(), id);
                Some(id)
            }
            Err(e) => {
                self.fail(e);
                None
            }
        }
    }

    fn channel(&mut self, topic: &str, schema_id: u16) -> Option<u16> {
        if let Some(id) = self.channels.get(topic) {
            return Some(*id);
        }
        let md: BTreeMap<String, String> = [
            ("role".to_string(), self.meta.role.name().to_string()),
            ("incarnation".to_string(), self.meta.incarnation.to_string()),
            ("mode".to_string(), self.meta.mode.name().to_string()),
        ]
        .into_iter()
        .collect();
        let r = self.w.as_mut()?.add_channel(schema_id, topic, "json", &md);
        match r {
            Ok(id) => {
                self.channels.insert(topic.to_string(), id);
                Some(id)
            }
            Err(e) => {
                self.fail(e);
                None
            }
        }
    }

    fn write(&mut self, channel_id: u16, log_time: u64, data: &[u8]) {
        let seq = self.sequence.entry(channel_id).or_insert(0);
        *seq = seq.wrapping_add(1);
        let header = MessageHeader {
            channel_id,
            sequence: *seq,
            log_time,
            publish_time: log_time,
        };
        let Some(w) = self.w.as_mut() else {
            return;
        };
        match w.write_to_known_channel(&header, data) {
            Ok(()) => self.messages += 1,
            Err(e) => self.fail(e),
        }
    }

    fn sample_schema(&mut self, hop: Hop, end: TapEnd) -> Option<u16> {
        let (name, schema) = channels::sample_schema(hop, end);
        self.schema(&name, || schema)
    }

    /// One tapped sample.
    pub fn sample(&mut self, hop: Hop, end: TapEnd, ev: &SampleEvent) {
        let v = channels::sample_json(&ev.sample, end, ev.t_ns, ev.accepted);
        self.sample_encoded(hop, end, ev.t_ns, &channels::to_bytes(&v));
    }

    /// One tapped sample already encoded (`channels::sample_json`, as
    /// bytes): the writer encodes once for this and the live frames.
    pub fn sample_encoded(&mut self, hop: Hop, end: TapEnd, t_ns: u64, message: &[u8]) {
        let Some(schema) = self.sample_schema(hop, end) else {
            return;
        };
        let topic = sample_topic(self.meta.mode, hop, end);
        if let Some(ch) = self.channel(&topic, schema) {
            self.write(ch, t_ns, message);
        }
    }

    /// Every event waiting in `taps`; returns how many.
    pub fn drain_taps(&mut self, taps: &mut [TapRx]) -> u64 {
        let mut n = 0;
        for t in taps.iter_mut() {
            let (hop, end) = (t.hop, t.end);
            n += t.events.drain(|ev| self.sample(hop, end, ev)) as u64;
        }
        n
    }

    /// One step's row; `default` gives the row schema's fields.
    pub fn row<R: Serialize + Default>(&mut self, wake_ns: u64, index: u64, row: &R) {
        let v = channels::row_json(wake_ns, index, row);
        self.row_encoded::<R>(wake_ns, &channels::to_bytes(&v));
    }

    /// One row already encoded (`channels::row_json`, as bytes).
    pub fn row_encoded<R: Serialize + Default>(&mut self, wake_ns: u64, message: &[u8]) {
        let role = self.meta.role;
        let Some(schema) = self.schema(&channels::row_schema_name(role), || {
            channels::row_schema(role, &channels::row_json(0, 0, &R::default()))
        }) else {
            return;
        };
        let Some(ch) = self.channel(&rows_topic(self.meta.mode, role), schema) else {
            return;
        };
        self.write(ch, wake_ns, message);
    }

    /// One interval's statistics.
    pub fn stats(&mut self, s: &StatsSample) {
        let Some(schema) = self.schema(channels::STATS_SCHEMA, channels::stats_schema) else {
            return;
        };
        let Some(ch) = self.channel(&stats_topic(self.meta.mode, self.meta.role), schema) else {
            return;
        };
        let data = serde_json::to_vec(s).unwrap_or_default();
        self.write(ch, s.t_ns, &data);
    }

    /// Closes the open chunk if [`CHUNK_S`] passed since the last one, so
    /// the file is readable up to here after a crash.
    pub fn maybe_close_chunk(&mut self, now_ns: u64) {
        if now_ns.saturating_sub(self.last_chunk_ns) < (CHUNK_S * 1e9) as u64 {
            return;
        }
        self.last_chunk_ns = now_ns;
        self.close_chunk();
    }

    /// Closes the open chunk and pushes it to the file now.
    pub fn close_chunk(&mut self) {
        if let Some(w) = self.w.as_mut()
            && let Err(e) = w.flush()
        {
            self.fail(e);
        }
    }

    /// Writes `telepass.end` (with `end` as its fields) and the summary.
    /// Returns the first error of the whole recording, if any.
    pub fn finish(mut self, end: &[(&str, String)]) -> Result<u64, String> {
        if let Some(mut w) = self.w.take() {
            let mut m: BTreeMap<String, String> = end
                .iter()
                .map(|(k, v)| (k.to_string(), v.clone()))
                .collect();
            m.insert("messages".into(), self.messages.to_string());
            m.insert("role".into(), self.meta.role.name().to_string());
            m.insert("incarnation".into(), self.meta.incarnation.to_string());
            m.insert("mode".into(), self.meta.mode.name().to_string());
            let r = w
                .write_metadata(&Metadata {
                    name: META_END.into(),
                    metadata: m,
                })
                .and_then(|_| w.finish().map(|_| ()));
            if let Err(e) = r {
                self.fail(e);
            }
        }
        match self.error {
            Some(e) => Err(e),
            None => Ok(self.messages),
        }
    }
}
