//! One recording from several (a run's processes, every incarnation, every
//! mode), streamed record by record so an hours-long soak merges in bounded
//! memory beyond the input files themselves. A damaged input (a process
//! killed with `kill -9`) contributes what is readable and is named in the
//! report and in the `telepass.merge` metadata.

use std::collections::{BTreeMap, HashMap, HashSet};
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use mcap::read::{ChunkFlattener, Options};
use mcap::records::{MessageHeader, Metadata, Record};
use mcap::{Attachment, WriteOptions};

use crate::RecordError;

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

fn err(path: &Path, e: impl std::fmt::Display) -> RecordError {
    RecordError::Recording {
        path: path.to_path_buf(),
        reason: e.to_string(),
    }
}

/// Writes `inputs` into `out` (created; replaced if it exists).
pub fn merge(inputs: &[PathBuf], out: &Path) -> Result<MergeReport, RecordError> {
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| RecordError::io(dir, e))?;
    }
    // Written next to the target and renamed: a failed merge never leaves
    // half a file under the name the user asked for.
    let tmp = out.with_extension("mcap.partial");
    let file = File::create(&tmp).map_err(|e| RecordError::io(&tmp, e))?;
    let mut w = WriteOptions::new()
        .compression(Some(mcap::Compression::Zstd))
        .library(concat!("telepass ", env!("CARGO_PKG_VERSION")))
        .create(BufWriter::new(file))
        .map_err(|e| err(&tmp, e))?;
    let mut report = MergeReport::default();
    let mut attached: HashSet<(String, Vec<u8>)> = HashSet::new();
    for input in inputs {
        let bytes = std::fs::read(input).map_err(|e| RecordError::io(input, e))?;
        let mut got = MergedInput {
            path: input.clone(),
            messages: 0,
            damage: None,
        };
        let reader = ChunkFlattener::new_with_options(
            &bytes,
            Options::IgnoreEndMagic | Options::ValidateChunkCrcs,
        )
        .map_err(|e| err(input, e))?;
        let mut schemas: HashMap<u16, u16> = HashMap::new();
        let mut channels: HashMap<u16, u16> = HashMap::new();
        let mut footer = false;
        for r in reader {
            let r = match r {
                Ok(r) => r,
                Err(e) => {
                    got.damage = Some(format!("unreadable after {} messages: {e}", got.messages));
                    break;
                }
            };
            match r {
                Record::Schema { header, data } => {
                    let id = w
                        .add_schema(&header.name, &header.encoding, &data)
                        .map_err(|e| err(&tmp, e))?;
                    schemas.insert(header.id, id);
                }
                Record::Channel(c) => {
                    let schema = schemas.get(&c.schema_id).copied().unwrap_or(0);
                    let id = w
                        .add_channel(schema, &c.topic, &c.message_encoding, &c.metadata)
                        .map_err(|e| err(&tmp, e))?;
                    channels.insert(c.id, id);
                }
                Record::Message { header, data } => {
                    let Some(&channel_id) = channels.get(&header.channel_id) else {
                        got.damage = Some(format!(
                            "message {} names unknown channel {}",
                            got.messages, header.channel_id
                        ));
                        break;
                    };
                    w.write_to_known_channel(
                        &MessageHeader {
                            channel_id,
                            ..header
                        },
                        &data,
                    )
                    .map_err(|e| err(&tmp, e))?;
                    got.messages += 1;
                }
                // One copy of each (every process attaches the same config).
                Record::Attachment { header, data, .. }
                    if attached.insert((header.name.clone(), data.to_vec())) =>
                {
                    w.attach(&Attachment {
                        log_time: header.log_time,
                        create_time: header.create_time,
                        name: header.name,
                        media_type: header.media_type,
                        data,
                    })
                    .map_err(|e| err(&tmp, e))?;
                }
                Record::Metadata(m) => w.write_metadata(&m).map_err(|e| err(&tmp, e))?,
                Record::Footer(_) => footer = true,
                _ => {}
            }
        }
        if got.damage.is_none() && !footer {
            got.damage = Some(format!(
                "no footer after {} messages: its writer did not finish (killed?)",
                got.messages
            ));
        }
        report.messages += got.messages;
        report.inputs.push(got);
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
    std::fs::rename(&tmp, out).map_err(|e| RecordError::io(out, e))?;
    Ok(report)
}
