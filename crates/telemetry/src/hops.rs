//! Per-hop counters as written into a result: what a receiver got (and
//! rejected, per reason) and what a sender sent.

use protocol::{Hop, RejectCounts};
use serde::{Deserialize, Serialize};

use crate::TelemetryError;
use crate::hist::{HistDump, MAX_PERIOD_NS};
use crate::live::Hist;
use crate::seqmap::SeqMap;
use rt::LatencyHistogram;

/// Rejections per reason, as written into a result.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Rejects {
    pub non_finite: u64,
    pub out_of_range: u64,
    pub seq_backwards: u64,
    pub duplicate: u64,
    pub bad_mode: u64,
}

impl From<&RejectCounts> for Rejects {
    fn from(c: &RejectCounts) -> Self {
        Self {
            non_finite: c.non_finite,
            out_of_range: c.out_of_range,
            seq_backwards: c.seq_backwards,
            duplicate: c.duplicate,
            bad_mode: c.bad_mode,
        }
    }
}

impl Rejects {
    pub fn total(&self) -> u64 {
        self.non_finite + self.out_of_range + self.seq_backwards + self.duplicate + self.bad_mode
    }

    pub fn add(&mut self, o: &Rejects) {
        self.non_finite += o.non_finite;
        self.out_of_range += o.out_of_range;
        self.seq_backwards += o.seq_backwards;
        self.duplicate += o.duplicate;
        self.bad_mode += o.bad_mode;
    }
}

/// What the receiving end of one hop recorded: every sample that arrived
/// (its sequence number, before validation: what arrived, not what was
/// used) and the IPC latency of the accepted ones. The validator itself
/// belongs to the loop's receive lane; its counts come in at the dump.
#[derive(Debug)]
pub struct RxStats {
    pub hop: Hop,
    pub received: u64,
    pub receive_errors: u64,
    pub seen: SeqMap,
    latency: Hist,
}

impl RxStats {
    /// `seq_capacity`: highest sequence number the run can carry (see
    /// [`SeqMap::capacity_for`]).
    pub fn new(hop: Hop, seq_capacity: u64) -> Result<Self, TelemetryError> {
        Ok(Self {
            hop,
            received: 0,
            receive_errors: 0,
            seen: SeqMap::new(seq_capacity),
            latency: Hist::new(&format!("{}_latency", hop.name()), MAX_PERIOD_NS)?,
        })
    }

    /// Counts a sample that arrived and records its sequence number.
    #[inline]
    pub fn on_receive(&mut self, seq: u64) {
        self.received += 1;
        self.seen.mark(seq);
    }

    /// IPC latency of an accepted sample: receive time − the stamp of its
    /// last transmission (the shim's tx stamp, or the sender's send time).
    #[inline]
    pub fn record_latency(&mut self, rx_ns: u64, tx_ns: u64) {
        self.latency.record(rx_ns.saturating_sub(tx_ns));
    }

    pub fn latency(&self) -> &LatencyHistogram {
        self.latency.cum()
    }

    pub fn latency_mut(&mut self) -> &mut Hist {
        &mut self.latency
    }

    /// After the run, with the validator's counts.
    pub fn dump(&self, accepted: u64, rejects: &RejectCounts) -> HopRx {
        HopRx {
            hop: self.hop,
            received: self.received,
            accepted,
            rejected: rejects.total(),
            rejects: Rejects::from(rejects),
            receive_errors: self.receive_errors,
            latency: HistDump::of(self.latency.cum()),
        }
    }
}

/// [`RxStats`] after the run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HopRx {
    pub hop: Hop,
    pub received: u64,
    pub accepted: u64,
    pub rejected: u64,
    pub rejects: Rejects,
    pub receive_errors: u64,
    pub latency: HistDump,
}

/// Sending end of one hop.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct HopTx {
    pub hop: Hop,
    pub sent: u64,
    /// Loans or sends iceoryx2 refused (the sample was not sent).
    pub send_errors: u64,
}

impl HopTx {
    pub fn new(hop: Hop) -> Self {
        Self {
            hop,
            sent: 0,
            send_errors: 0,
        }
    }
}
