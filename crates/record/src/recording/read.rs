//! Reading a recording whole, in file order, as far as it is readable: a
//! file cut short by a crash or damaged on disk gives every message before
//! the damage and says what is wrong ([`Recording::damage`]).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use mcap::read::{ChunkFlattener, Options};
use mcap::records::Record;

use crate::RecordError;

/// A channel and its schema.
#[derive(Debug, Clone, PartialEq)]
pub struct Channel {
    pub id: u16,
    pub topic: String,
    pub message_encoding: String,
    pub metadata: BTreeMap<String, String>,
    pub schema_name: String,
    pub schema_encoding: String,
    pub schema: Vec<u8>,
}

impl Channel {
    pub fn meta(&self, key: &str) -> Option<&str> {
        self.metadata.get(key).map(String::as_str)
    }
}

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
pub fn read(path: &Path) -> Result<Recording, RecordError> {
    let bytes = std::fs::read(path).map_err(|e| RecordError::io(path, e))?;
    if !bytes.starts_with(mcap::MAGIC) {
        return Err(RecordError::Recording {
            path: path.to_path_buf(),
            reason: "not an MCAP file (no MCAP magic at the start)".into(),
        });
    }
    let mut rec = Recording {
        path: path.to_path_buf(),
        ..Recording::default()
    };
    let reader = ChunkFlattener::new_with_options(
        &bytes,
        Options::IgnoreEndMagic | Options::ValidateChunkCrcs,
    )
    .map_err(|e| RecordError::Recording {
        path: path.to_path_buf(),
        reason: e.to_string(),
    })?;
    let mut schemas: BTreeMap<u16, (String, String, Vec<u8>)> = BTreeMap::new();
    let mut footer = false;
    for r in reader {
        let r = match r {
            Ok(r) => r,
            Err(e) => {
                rec.damage = Some(format!(
                    "unreadable after {} messages: {e}",
                    rec.messages.len()
                ));
                return Ok(rec);
            }
        };
        match r {
            Record::Schema { header, data } => {
                schemas.insert(header.id, (header.name, header.encoding, data.into_owned()));
            }
            Record::Channel(c) => {
                let (schema_name, schema_encoding, schema) =
                    schemas.get(&c.schema_id).cloned().unwrap_or_default();
                rec.channels.insert(
                    c.id,
                    Channel {
                        id: c.id,
                        topic: c.topic,
                        message_encoding: c.message_encoding,
                        metadata: c.metadata,
                        schema_name,
                        schema_encoding,
                        schema,
                    },
                );
            }
            Record::Message { header, data } => {
                if !rec.channels.contains_key(&header.channel_id) {
                    rec.damage = Some(format!(
                        "message {} names unknown channel {}",
                        rec.messages.len(),
                        header.channel_id
                    ));
                    return Ok(rec);
                }
                rec.messages.push(Message {
                    channel: header.channel_id,
                    sequence: header.sequence,
                    log_time: header.log_time,
                    publish_time: header.publish_time,
                    data: data.into_owned(),
                });
            }
            Record::Attachment { header, data, .. } => rec.attachments.push(AttachmentData {
                name: header.name,
                media_type: header.media_type,
                log_time: header.log_time,
                create_time: header.create_time,
                data: data.into_owned(),
            }),
            Record::Metadata(m) => rec.metadata.push((m.name, m.metadata)),
            Record::Footer(_) => footer = true,
            _ => {}
        }
    }
    if !footer {
        rec.damage = Some(format!(
            "no footer after {} messages: its writer did not finish (killed?)",
            rec.messages.len()
        ));
    }
    Ok(rec)
}

impl Recording {
    /// Writes this recording (possibly edited) as a new, whole MCAP file:
    /// every channel, message, attachment and metadata record, in order.
    pub fn write_to(&self, path: &Path) -> Result<(), RecordError> {
        let err = |e: mcap::McapError| RecordError::Recording {
            path: path.to_path_buf(),
            reason: e.to_string(),
        };
        let file = std::fs::File::create(path).map_err(|e| RecordError::io(path, e))?;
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
            let schema = w
                .add_schema(&c.schema_name, &c.schema_encoding, &c.schema)
                .map_err(err)?;
            let id = w
                .add_channel(schema, &c.topic, &c.message_encoding, &c.metadata)
                .map_err(err)?;
            ids.insert(c.id, id);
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
