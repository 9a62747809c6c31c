//! `<role>-<incarnation>.seq.json`: the sequence numbers a process sent and
//! received on each hop (and, for the shim, what its link did with them),
//! written at the end of its run for the soak's per-sequence accounting.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::RuntimeError;
use crate::live::LiveEnd;
use crate::seqmap::{SeqDump, SeqSet};

/// One direction of the shim's link, by sequence number.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct LinkSeq {
    /// "forward" (master → slave) or "backward".
    pub direction: String,
    /// The reorder policy: "deliver_all", "drop_late" or "fifo".
    pub reorder: String,
    /// Accepted by the shim's validator and given to the link model.
    pub offered: SeqSet,
    /// Lost by the link model (its verdict, never pushed).
    pub lost: SeqSet,
    /// Refused by the full delay line.
    pub overflow: SeqSet,
    /// Still held by the delay line when the shim stopped.
    pub in_flight_at_stop: SeqSet,
    /// Discarded by the delay line's policy (drop_late, relay supersede),
    /// as it counts them; their seqs are the offered ones in no other set.
    pub policy_dropped: u64,
    /// Held at the stop but not identified by the drain (a relay's drain
    /// supersedes instead of releasing): in `offered` and no other set.
    pub in_flight_unidentified: u64,
}

/// Everything one process knows by sequence number.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct SeqFile {
    pub role: String,
    pub incarnation: u32,
    pub pid: u32,
    /// Published, per hop (`name` = hop name, e.g. "master_to_shim").
    pub tx: Vec<SeqDump>,
    /// Received (before validation), per hop.
    pub rx: Vec<SeqDump>,
    /// Shim only.
    pub link: Vec<LinkSeq>,
    /// Memory over the run, when live results were on.
    pub live: Option<LiveEnd>,
}

impl SeqFile {
    pub fn tx(&self, hop: &str) -> Option<&SeqDump> {
        self.tx.iter().find(|d| d.name == hop)
    }

    pub fn rx(&self, hop: &str) -> Option<&SeqDump> {
        self.rx.iter().find(|d| d.name == hop)
    }

    pub fn link(&self, direction: &str) -> Option<&LinkSeq> {
        self.link.iter().find(|l| l.direction == direction)
    }
}

pub fn write_seq_file(path: &Path, f: &SeqFile) -> Result<(), RuntimeError> {
    let text = serde_json::to_string(f).map_err(|source| RuntimeError::Json {
        path: path.to_path_buf(),
        source,
    })?;
    std::fs::write(path, text + "\n").map_err(|e| RuntimeError::io(path, e))
}

pub fn read_seq_file(path: &Path) -> Result<SeqFile, RuntimeError> {
    let text = std::fs::read_to_string(path).map_err(|e| RuntimeError::io(path, e))?;
    serde_json::from_str(&text).map_err(|source| RuntimeError::Json {
        path: path.to_path_buf(),
        source,
    })
}

pub fn reorder_name(p: link::ReorderPolicy) -> &'static str {
    match p {
        link::ReorderPolicy::DeliverAll => "deliver_all",
        link::ReorderPolicy::DropLate => "drop_late",
        link::ReorderPolicy::Fifo => "fifo",
    }
}
