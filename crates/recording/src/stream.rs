//! The one reader of recordings: every record in file order, streamed from
//! the file through `mcap`'s sans-io reader. What it holds at once is one
//! record, the zstd decoder's window and a read buffer — not the file, not a
//! chunk's messages — so an hours-long soak reads in the memory of a short
//! run. [`super::read`] builds the whole-file view on it.
//!
//! A file cut short or damaged gives every record before the damage and
//! says what is wrong ([`Ended::damage`]): as the reader got that far, the
//! visitor has already seen everything readable.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufReader, ErrorKind, Read};
use std::ops::ControlFlow;
use std::path::Path;

use mcap::records::Record;
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};

use crate::RecordingError;

/// Bytes handed to the reader per read at most: a corrupt length asks for
/// more than the file holds, and must not be allocated up front.
const READ_AT_ONCE: usize = 1 << 20;
/// The largest record (message, attachment, summary record) believed. A
/// recording's are kilobytes; a length beyond this is damage, not a reason
/// to allocate it.
pub const RECORD_LIMIT: usize = 64 << 20;
const BUFFER: usize = 128 << 10;

/// A channel and its schema.
#[derive(Debug, Clone, PartialEq)]
pub struct Channel {
    pub id: u16,
    pub topic: String,
    pub message_encoding: String,
    pub metadata: BTreeMap<String, String>,
    /// Empty (all three) for a channel without a schema.
    pub schema_name: String,
    pub schema_encoding: String,
    pub schema: Vec<u8>,
}

impl Channel {
    pub fn meta(&self, key: &str) -> Option<&str> {
        self.metadata.get(key).map(String::as_str)
    }
}

/// One message, borrowed from the reader until the visitor returns.
#[derive(Debug, Clone, Copy)]
pub struct MessageRef<'a> {
    pub sequence: u32,
    pub log_time: u64,
    pub publish_time: u64,
    pub data: &'a [u8],
}

/// One attachment, borrowed like a message.
#[derive(Debug, Clone, Copy)]
pub struct AttachmentRef<'a> {
    pub name: &'a str,
    pub media_type: &'a str,
    pub log_time: u64,
    pub create_time: u64,
    pub data: &'a [u8],
}

/// What the visitor of [`stream`] sees, in file order.
#[derive(Debug)]
pub enum Item<'a> {
    /// A channel, when it is first defined (the summary's copy of an
    /// unchanged channel is not repeated).
    Channel(&'a Channel),
    Message {
        channel: &'a Channel,
        message: MessageRef<'a>,
    },
    Attachment(AttachmentRef<'a>),
    Metadata {
        name: String,
        metadata: BTreeMap<String, String>,
    },
}

/// How a stream ended.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Ended {
    pub messages: u64,
    pub channels: usize,
    /// Why reading stopped early, or that the file has no footer (its
    /// writer never finished); None for a whole, intact file (and for one
    /// whose visitor stopped first).
    pub damage: Option<String>,
    /// The visitor stopped the stream before the end.
    pub stopped: bool,
}

impl Ended {
    /// "N messages on M channels" (and the damage, if any).
    pub fn describe(&self) -> String {
        let mut s = format!("{} messages on {} channels", self.messages, self.channels);
        if let Some(d) = &self.damage {
            s.push_str(&format!(" ({d})"));
        }
        s
    }
}

/// Opens `path` and reads past the magic; refuses a file without it.
fn open(path: &Path) -> Result<BufReader<File>, RecordingError> {
    let file = File::open(path).map_err(|e| RecordingError::io(path, e))?;
    let mut file = BufReader::with_capacity(BUFFER, file);
    let mut magic = [0u8; 8];
    match file.read_exact(&mut magic) {
        Ok(()) if magic == *mcap::MAGIC => Ok(file),
        Ok(()) => Err(RecordingError::NotMcap(path.to_path_buf())),
        Err(e) if e.kind() == ErrorKind::UnexpectedEof => {
            Err(RecordingError::NotMcap(path.to_path_buf()))
        }
        Err(e) => Err(RecordingError::io(path, e)),
    }
}

/// Hands the reader up to `need` more bytes of `file`; 0 at its end.
fn fill(reader: &mut LinearReader, file: &mut impl Read, need: usize) -> std::io::Result<()> {
    let buf = reader.insert(need.clamp(1, READ_AT_ONCE));
    let n = loop {
        match file.read(buf) {
            Err(e) if e.kind() == ErrorKind::Interrupted => continue,
            r => break r?,
        }
    };
    reader.notify_read(n);
    Ok(())
}

/// Reads `path` from start to end, handing `visit` every channel, message,
/// attachment and metadata record as it passes. Only an unreadable file or
/// one that is not MCAP at all is an error (and whatever `visit` returns);
/// damage further in ends the stream and is reported in [`Ended`].
pub fn stream<E: From<RecordingError>>(
    path: &Path,
    mut visit: impl FnMut(Item<'_>) -> Result<ControlFlow<()>, E>,
) -> Result<Ended, E> {
    let mut file = open(path)?;
    let mut reader = LinearReader::new_with_options(
        LinearReaderOptions::default()
            .with_skip_start_magic(true)
            .with_skip_end_magic(true)
            .with_validate_chunk_crcs(true)
            .with_record_length_limit(RECORD_LIMIT),
    );
    let mut schemas: BTreeMap<u16, (String, String, Vec<u8>)> = BTreeMap::new();
    let mut channels: BTreeMap<u16, Channel> = BTreeMap::new();
    let mut end = Ended::default();
    let mut footer = false;
    while let Some(event) = reader.next_event() {
        let record = match event {
            Ok(LinearReadEvent::ReadRequest(need)) => {
                fill(&mut reader, &mut file, need).map_err(|e| RecordingError::io(path, e))?;
                continue;
            }
            Ok(LinearReadEvent::Record { opcode, data }) => mcap::parse_record(opcode, data),
            Err(e) => Err(e),
        };
        let record = match record {
            Ok(r) => r,
            Err(e) => {
                end.damage = Some(format!("unreadable after {} messages: {e}", end.messages));
                break;
            }
        };
        let flow = match record {
            Record::Schema { header, data } => {
                schemas.insert(header.id, (header.name, header.encoding, data.into_owned()));
                ControlFlow::Continue(())
            }
            Record::Channel(c) => {
                let (schema_name, schema_encoding, schema) =
                    schemas.get(&c.schema_id).cloned().unwrap_or_default();
                let ch = Channel {
                    id: c.id,
                    topic: c.topic,
                    message_encoding: c.message_encoding,
                    metadata: c.metadata,
                    schema_name,
                    schema_encoding,
                    schema,
                };
                if channels.get(&ch.id) == Some(&ch) {
                    ControlFlow::Continue(())
                } else {
                    let id = ch.id;
                    channels.insert(id, ch);
                    match channels.get(&id) {
                        Some(ch) => visit(Item::Channel(ch))?,
                        None => ControlFlow::Continue(()),
                    }
                }
            }
            Record::Message { header, data } => {
                let Some(channel) = channels.get(&header.channel_id) else {
                    end.damage = Some(format!(
                        "message {} names unknown channel {}",
                        end.messages, header.channel_id
                    ));
                    break;
                };
                end.messages += 1;
                visit(Item::Message {
                    channel,
                    message: MessageRef {
                        sequence: header.sequence,
                        log_time: header.log_time,
                        publish_time: header.publish_time,
                        data: &data,
                    },
                })?
            }
            Record::Attachment { header, data, .. } => visit(Item::Attachment(AttachmentRef {
                name: &header.name,
                media_type: &header.media_type,
                log_time: header.log_time,
                create_time: header.create_time,
                data: &data,
            }))?,
            Record::Metadata(m) => visit(Item::Metadata {
                name: m.name,
                metadata: m.metadata,
            })?,
            Record::Footer(_) => {
                footer = true;
                ControlFlow::Continue(())
            }
            _ => ControlFlow::Continue(()),
        };
        if flow.is_break() {
            end.stopped = true;
            break;
        }
    }
    end.channels = channels.len();
    if end.damage.is_none() && !end.stopped && !footer {
        end.damage = Some(format!(
            "no footer after {} messages: its writer did not finish (killed?)",
            end.messages
        ));
    }
    Ok(end)
}
