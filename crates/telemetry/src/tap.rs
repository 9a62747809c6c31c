//! What a recording is made of, as it leaves the loop: every sample a lane
//! sent or received (one SPSC ring per lane, so each keeps its own order)
//! and every step's row with the moment the loop woke for it. The loop only
//! pushes (no allocation, no wait: a full ring counts the event as dropped
//! and the recording says it is incomplete); the writer thread drains.

use protocol::{AnySample, Hop};

use crate::ring::{Consumer, Producer, ring};

/// One sample as a lane saw it.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct SampleEvent {
    /// Sent: the sample's last transmission stamp. Received: the receive
    /// time the lane stamped (the loop's wake time, or the start time for
    /// the backlog).
    pub t_ns: u64,
    /// Received: the validator accepted it (only accepted samples reach a
    /// device). Sent: always true.
    pub accepted: bool,
    pub sample: AnySample,
}

/// Which end of a hop a tap is on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TapEnd {
    Sent,
    Received,
}

// In recording topics (`/<mode>/<hop>/sent`).
names::names!(TapEnd { Sent => "sent", Received => "received" });

/// The loop's end of a tap.
pub type TapTx = Producer<SampleEvent>;

/// The writer's end of a tap, labelled with its hop and end.
#[derive(Debug)]
pub struct TapRx {
    pub hop: Hop,
    pub end: TapEnd,
    pub events: Consumer<SampleEvent>,
}

/// A tap of `capacity` events (at least) on `end` of `hop`.
pub fn tap(hop: Hop, end: TapEnd, capacity: usize) -> (TapTx, TapRx) {
    let (tx, events) = ring(capacity.max(64));
    (tx, TapRx { hop, end, events })
}

/// A step's telemetry row with its place on the timeline: the step index
/// and the loop's wake time for it. A replay assigns each received sample
/// to the step whose wake follows its receive time.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StepRow<R> {
    pub wake_ns: u64,
    pub index: u64,
    pub row: R,
}
