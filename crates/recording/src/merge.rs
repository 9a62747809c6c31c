//! One recording from several (a run's processes, every incarnation, every
//! mode), each input streamed record by record ([`super::stream`]) into the
//! output, so an hours-long soak merges in the memory of a short run. A
//! damaged input (a process killed with `kill -9`) contributes what is
//! readable and is named in the report and in the `telepass.merge` metadata.

use std::collections::{BTreeMap, HashMap, HashSet};
use std::fs::File;
use std::io::BufWriter;
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};

use mcap::records::{MessageHeader, Metadata};
use mcap::{Attachment, WriteOptions};

use super::read::add_channel;
use super::stream::{Ended, Item, stream};
use crate::RecordingError;

/// What each input contributed.
#[derive(Debug, Clone, PartialEq)]
pub struct MergedInput {
    pub path: PathBuf,
    pub messages: u64,
    /// As in [`super::Recording::damage`].
    pub damage: Option<String>,
}

#[derive(Debug, Clone, PartialEq, Default)]
pub struct MergeReport {
    pub inputs: Vec<MergedInput>,
    pub messages: u64,
}

fn err(path: &Path, e: impl std::fmt::Display) -> RecordingError {
    RecordingError::Recording {
        path: path.to_path_buf(),
        reason: e.to_string(),
    }
}

/// Writes `inputs` into `out` (created; replaced if it exists).
pub fn merge(inputs: &[PathBuf], out: &Path) -> Result<MergeReport, RecordingError> {
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| RecordingError::io(dir, e))?;
    }
    // Written next to the target and renamed: a failed merge never leaves
    // half a file under the name the user asked for.
    let tmp = out.with_extension("mcap.partial");
    let file = File::create(&tmp).map_err(|e| RecordingError::io(&tmp, e))?;
    let mut w = WriteOptions::new()
        .compression(Some(mcap::Compression::Zstd))
        .library(concat!("telepass ", env!("CARGO_PKG_VERSION")))
        .create(BufWriter::new(file))
        .map_err(|e| err(&tmp, e))?;
    let mut report = MergeReport::default();
    let mut attached: HashSet<(String, Vec<u8>)> = HashSet::new();
    for input in inputs {
        let mut channels: HashMap<u16, u16> = HashMap::new();
        let read = stream(input, |item| -> Result<_, RecordingError> {
            match item {
                Item::Channel(c) => {
                    channels.insert(c.id, add_channel(&mut w, c).map_err(|e| err(&tmp, e))?);
                }
                Item::Message { channel, message } => {
                    // The stream defines every channel before its messages.
                    let channel_id = channels.get(&channel.id).copied().unwrap_or_default();
                    let header = MessageHeader {
                        channel_id,
                        sequence: message.sequence,
                        log_time: message.log_time,
                        publish_time: message.publish_time,
                    };
                    w.write_to_known_channel(&header, message.data)
                        .map_err(|e| err(&tmp, e))?;
                }
                // One copy of each (every process attaches the same config).
                Item::Attachment(a) if attached.insert((a.name.to_string(), a.data.to_vec())) => {
                    w.attach(&Attachment {
                        log_time: a.log_time,
                        create_time: a.create_time,
                        name: a.name.to_string(),
                        media_type: a.media_type.to_string(),
                        data: std::borrow::Cow::Borrowed(a.data),
                    })
                    .map_err(|e| err(&tmp, e))?;
                }
                Item::Attachment(_) => {}
                Item::Metadata { name, metadata } => w
                    .write_metadata(&Metadata { name, metadata })
                    .map_err(|e| err(&tmp, e))?,
            }
            Ok(ControlFlow::Continue(()))
        });
        let read = match read {
            Ok(r) => r,
            // Killed before its header reached the disk: nothing to add.
            Err(RecordingError::NotMcap(_)) => Ended {
                damage: Some("not an MCAP file (no MCAP magic at the start)".into()),
                ..Ended::default()
            },
            Err(e) => return Err(e),
        };
        report.messages += read.messages;
        report.inputs.push(MergedInput {
            path: input.clone(),
            messages: read.messages,
            damage: read.damage,
        });
    }
    let mut md = BTreeMap::new();
    for (i, input) in report.inputs.iter().enumerate() {
        let name = input
            .path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let state = match &input.damage {
            Some(d) => format!("{} messages; {d}", input.messages),
            None => format!("{} messages", input.messages),
        };
        md.insert(format!("input.{i}.{name}"), state);
    }
    w.write_metadata(&Metadata {
        name: "telepass.merge".into(),
        metadata: md,
    })
    .map_err(|e| err(&tmp, e))?;
    w.finish().map_err(|e| err(&tmp, e))?;
    drop(w);
    std::fs::rename(&tmp, out).map_err(|e| RecordingError::io(out, e))?;
    Ok(report)
}
