//! `<role>-<incarnation>.seq.json`: the sequence numbers a process sent and
//! received on each hop (and, for the shim, what its link did with them),
//! written at the end of its run for the soak's per-sequence accounting.

use link::ReorderPolicy;
use protocol::{Hop, Role};
use serde::{Deserialize, Serialize};

use telemetry::seqmap::{SeqDump, SeqSet};

pub use protocol::Direction;

/// One direction of the shim's link, by sequence number.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct LinkSeq {
    pub direction: Direction,
    pub reorder: ReorderPolicy,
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

impl LinkSeq {
    /// A direction of which nothing is known (its shim wrote no accounting):
    /// every set empty, and the strict policy, so nothing is excused.
    pub fn unknown(direction: Direction) -> Self {
        Self {
            direction,
            reorder: ReorderPolicy::DropLate,
            offered: SeqSet::default(),
            lost: SeqSet::default(),
            overflow: SeqSet::default(),
            in_flight_at_stop: SeqSet::default(),
            policy_dropped: 0,
            in_flight_unidentified: 0,
        }
    }
}

/// Everything one process knows by sequence number.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SeqFile {
    pub role: Role,
    pub incarnation: u32,
    pub pid: u32,
    /// Published, per hop (`name` = the hop).
    pub tx: Vec<SeqDump>,
    /// Received (before validation), per hop.
    pub rx: Vec<SeqDump>,
    /// Shim only.
    pub link: Vec<LinkSeq>,
    /// Memory over the run, when live results were on.
    pub live: Option<LiveEnd>,
}

impl SeqFile {
    pub fn tx(&self, hop: Hop) -> Option<&SeqDump> {
        self.tx.iter().find(|d| d.name == hop.name())
    }

    pub fn rx(&self, hop: Hop) -> Option<&SeqDump> {
        self.rx.iter().find(|d| d.name == hop.name())
    }

    pub fn link(&self, direction: Direction) -> Option<&LinkSeq> {
        self.link.iter().find(|l| l.direction == direction)
    }
}

/// What the writer measured over the run (memory), kept in the `.seq.json`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct LiveEnd {
    pub interval_s: f64,
    pub intervals: u64,
    /// Resident set at the start of the steady state (the second snapshot:
    /// after the loops' warm-up and the writer's own first interval).
    pub rss_kib_start: Option<u64>,
    pub rss_start_t_s: f64,
    /// Resident set at the last snapshot (after the loop ended).
    pub rss_kib_end: Option<u64>,
    pub rss_kib_max: Option<u64>,
    /// Minor faults of the loop thread between the two RSS readings.
    pub rt_minor_faults: Option<u64>,
}
