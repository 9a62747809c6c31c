//! A recording whole, in file order, as far as it is readable — for what
//! needs all of a small file at once (tests, editing a recording): built on
//! [`super::stream`], the one reader. A file cut short by a crash or
//! damaged on disk gives every message before the damage and says what is
//! wrong ([`Recording::damage`]).

use std::collections::BTreeMap;
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};

use super::stream::{Channel, Item, stream};
use crate::RecordingError;

/// One message.
#[derive(Debug, Clone, PartialEq)]
pub struct Message {
    pub channel: u16,
    pub sequence: u32,
    pub log_time: u64,
    pub publish_time: u64,
    pub data: Vec<u8>,
}

/// An attachment.
#[derive(Debug, Clone, PartialEq)]
pub struct AttachmentData {
    pub name: String,
    pub media_type: String,
    pub log_time: u64,
    pub create_time: u64,
    pub data: Vec<u8>,
}

/// A recording as read.
#[derive(Debug, Clone, Default)]
pub struct Recording {
    pub path: PathBuf,
    pub channels: BTreeMap<u16, Channel>,
    pub messages: Vec<Message>,
    pub attachments: Vec<AttachmentData>,
    pub metadata: Vec<(String, BTreeMap<String, String>)>,
    /// Why reading stopped early, or that the file has no footer (its
    /// writer never finished); None for a whole, intact file.
    pub damage: Option<String>,
}

impl Recording {
    pub fn channel(&self, id: u16) -> Option<&Channel> {
        self.channels.get(&id)
    }

    /// The attachment called `name`.
    pub fn attachment(&self, name: &str) -> Option<&AttachmentData> {
        self.attachments.iter().find(|a| a.name == name)
    }

    /// Every metadata record called `name`.
    pub fn metadata_named<'a>(
        &'a self,
        name: &'a str,
    ) -> impl Iterator<Item = &'a BTreeMap<String, String>> + 'a {
        self.metadata
            .iter()
            .filter(move |(n, _)| n == name)
            .map(|(_, m)| m)
    }

    /// Messages on channels whose topic is `topic`, in file order.
    pub fn on_topic<'a>(
        &'a self,
        topic: &'a str,
    ) -> impl Iterator<Item = (&'a Channel, &'a Message)> + 'a {
        self.messages.iter().filter_map(move |m| {
            let c = self.channels.get(&m.channel)?;
            (c.topic == topic).then_some((c, m))
        })
    }

    /// "N messages on M channels" (and the damage, if any).
    pub fn describe(&self) -> String {
        let mut s = format!(
            "{} messages on {} channels",
            self.messages.len(),
            self.channels.len()
        );
        if let Some(d) = &self.damage {
            s.push_str(&format!(" ({d})"));
        }
        s
    }
}

/// Reads `path` whole. Only an unreadable file or one that is not MCAP at
/// all is an error; damage further in is reported in the result.
pub fn read(path: &Path) -> Result<Recording, RecordingError> {
    let mut rec = Recording {
        path: path.to_path_buf(),
        ..Recording::default()
    };
    let end = stream(path, |item| -> Result<_, RecordingError> {
        match item {
            Item::Channel(c) => {
                rec.channels.insert(c.id, c.clone());
            }
            Item::Message { channel, message } => rec.messages.push(Message {
                channel: channel.id,
                sequence: message.sequence,
                log_time: message.log_time,
                publish_time: message.publish_time,
                data: message.data.to_vec(),
            }),
            Item::Attachment(a) => rec.attachments.push(AttachmentData {
                name: a.name.to_string(),
                media_type: a.media_type.to_string(),
                log_time: a.log_time,
                create_time: a.create_time,
                data: a.data.to_vec(),
            }),
            Item::Metadata { name, metadata } => rec.metadata.push((name, metadata)),
        }
        Ok(ControlFlow::Continue(()))
    })?;
    rec.damage = end.damage;
    Ok(rec)
}

impl Recording {
    /// Writes this recording (possibly edited) as a new, whole MCAP file:
    /// every channel, message, attachment and metadata record, in order.
    pub fn write_to(&self, path: &Path) -> Result<(), RecordingError> {
        let err = |e: mcap::McapError| RecordingError::Recording {
            path: path.to_path_buf(),
            reason: e.to_string(),
        };
        let file = std::fs::File::create(path).map_err(|e| RecordingError::io(path, e))?;
        let mut w = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .create(std::io::BufWriter::new(file))
            .map_err(err)?;
        for a in &self.attachments {
            w.attach(&mcap::Attachment {
                log_time: a.log_time,
                create_time: a.create_time,
                name: a.name.clone(),
                media_type: a.media_type.clone(),
                data: std::borrow::Cow::Borrowed(&a.data),
            })
            .map_err(err)?;
        }
        for (name, metadata) in &self.metadata {
            w.write_metadata(&mcap::records::Metadata {
                name: name.clone(),
                metadata: metadata.clone(),
            })
            .map_err(err)?;
        }
        let mut ids = BTreeMap::new();
        for c in self.channels.values() {
            ids.insert(c.id, add_channel(&mut w, c).map_err(err)?);
        }
        for m in &self.messages {
            let channel_id = ids.get(&m.channel).copied().unwrap_or_default();
            w.write_to_known_channel(
                &mcap::records::MessageHeader {
                    channel_id,
                    sequence: m.sequence,
                    log_time: m.log_time,
                    publish_time: m.publish_time,
                },
                &m.data,
            )
            .map_err(err)?;
        }
        w.finish().map_err(err)?;
        Ok(())
    }
}

/// `c` (and its schema) added to `w`; its id there.
pub(super) fn add_channel<W: std::io::Write + std::io::Seek>(
    w: &mut mcap::Writer<W>,
    c: &Channel,
) -> Result<u16, mcap::McapError> {
    // An empty encoding is the format's "no schema" (id 0).
    let schema = if c.schema_encoding.is_empty() {
        0
    } else {
        w.add_schema(&c.schema_name, &c.schema_encoding, &c.schema)?
    };
    w.add_channel(schema, &c.topic, &c.message_encoding, &c.metadata)
}
