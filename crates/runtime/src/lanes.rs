//! The two ends of a hop as the loops use them: the one receive path
//! (drain, count, validate, measure) and the one send path (publish,
//! count, mark the sequence number), whatever the sample type and port.

use protocol::{Hop, Limits, RxCounts, Validator, Wire};
use telemetry::Hist;
use telemetry::hops::{HopRx, HopTx, RxStats};
use telemetry::seqmap::SeqMap;
use telemetry::tap::{SampleEvent, TapEnd, TapRx, TapTx, tap};

use crate::RuntimeError;
use crate::port::{Inbox, Outbox};

/// The receiving end of one hop.
#[derive(Debug)]
pub struct RxLane<T, P> {
    port: P,
    pub validator: Validator,
    pub limits: Limits,
    pub stats: RxStats,
    /// Every sample received, for a recording (None: not recording).
    taps: Option<TapTx>,
    _t: core::marker::PhantomData<fn() -> T>,
}

impl<T: Wire, P: Inbox<T>> RxLane<T, P> {
    /// `seq_capacity`: highest sequence number the run can carry.
    pub fn new(port: P, hop: Hop, seq_capacity: u64) -> Result<Self, RuntimeError> {
        Ok(Self {
            port,
            validator: Validator::new(),
            limits: Limits::default(),
            stats: RxStats::new(hop, seq_capacity)?,
            taps: None,
            _t: core::marker::PhantomData,
        })
    }

    /// Records every sample this lane receives from now on, accepted or
    /// not, with its receive time; the writer drains the returned end.
    pub fn tap(&mut self, capacity: usize) -> TapRx {
        let (tx, rx) = tap(self.stats.hop, TapEnd::Received, capacity);
        self.taps = Some(tx);
        rx
    }

    /// Receives every queued sample: each is counted and its sequence
    /// number marked, then validated; each accepted one has its IPC latency
    /// (`rx_ns` − its last transmission) recorded and goes to `accept`.
    /// Nothing rejected ever reaches `accept`.
    #[inline]
    pub fn drain(&mut self, rx_ns: u64, accept: impl FnMut(T)) {
        self.drain_with(|| rx_ns, accept);
    }

    /// As [`drain`](Self::drain), reading the receive time from `now` only
    /// once a sample has arrived (a busy-polling reader then pays no clock
    /// read per empty poll).
    #[inline]
    pub fn drain_with(&mut self, mut now: impl FnMut() -> u64, mut accept: impl FnMut(T)) {
        let mut rx_ns = None;
        loop {
            match self.port.receive() {
                Ok(Some(v)) => {
                    self.stats.on_receive(v.seq());
                    let accepted = v.validate(&mut self.validator, &self.limits).is_ok();
                    if let Some(taps) = self.taps.as_mut() {
                        taps.push(SampleEvent {
                            t_ns: *rx_ns.get_or_insert_with(&mut now),
                            accepted,
                            sample: v.any(),
                        });
                    }
                    if accepted {
                        let t = *rx_ns.get_or_insert_with(&mut now);
                        self.stats.record_latency(t, v.tx_stamp_ns());
                        accept(v);
                    }
                }
                Ok(None) => break,
                Err(_) => {
                    self.stats.receive_errors += 1;
                    break;
                }
            }
        }
    }

    /// As [`drain`](Self::drain) for the samples found at the start
    /// (`now_ns`): they waited for this process, not for IPC, so no latency
    /// is recorded.
    pub fn drain_backlog(&mut self, now_ns: u64, mut accept: impl FnMut(T)) {
        while let Ok(Some(v)) = self.port.receive() {
            self.stats.on_receive(v.seq());
            let accepted = v.validate(&mut self.validator, &self.limits).is_ok();
            if let Some(taps) = self.taps.as_mut() {
                taps.push(SampleEvent {
                    t_ns: now_ns,
                    accepted,
                    sample: v.any(),
                });
            }
            if accepted {
                accept(v);
            }
        }
    }

    pub fn rejected(&self) -> u64 {
        self.validator.counts().total()
    }

    /// The lane's live counters.
    #[inline]
    pub fn counts(&self) -> RxCounts {
        RxCounts {
            received: self.stats.received,
            duplicates: self.stats.seen.duplicates(),
            reordered: self.stats.seen.reordered(),
            rejected: self.rejected(),
        }
    }

    pub fn connect(&mut self) {
        self.port.connect();
    }

    pub fn latency_mut(&mut self) -> &mut Hist {
        self.stats.latency_mut()
    }

    pub fn dump(&self) -> HopRx {
        self.stats
            .dump(self.validator.accepted(), self.validator.counts())
    }
}

/// The sending end of one hop.
#[derive(Debug)]
pub struct TxLane<P> {
    port: P,
    pub stats: HopTx,
    /// Every sequence number published (soak accounting).
    pub sent: SeqMap,
    /// Every sample published, for a recording (None: not recording).
    taps: Option<TapTx>,
}

impl<P> TxLane<P> {
    pub fn new(port: P, hop: Hop, seq_capacity: u64) -> Self {
        Self {
            port,
            stats: HopTx::new(hop),
            sent: SeqMap::new(seq_capacity),
            taps: None,
        }
    }

    /// Records every sample this lane publishes from now on.
    pub fn tap(&mut self, capacity: usize) -> TapRx {
        let (tx, rx) = tap(self.stats.hop, TapEnd::Sent, capacity);
        self.taps = Some(tx);
        rx
    }

    /// Publishes `v` (the port books iceoryx2's own allocation apart from
    /// ours: `rtalloc::booked_as_ipc`).
    #[inline]
    pub fn send<T: Wire>(&mut self, v: T) -> bool
    where
        P: Outbox<T>,
    {
        if self.port.publish(v) {
            self.stats.sent += 1;
            self.sent.mark(v.seq());
            if let Some(taps) = self.taps.as_mut() {
                taps.push(SampleEvent {
                    t_ns: v.tx_stamp_ns(),
                    accepted: true,
                    sample: v.any(),
                });
            }
            true
        } else {
            self.stats.send_errors += 1;
            false
        }
    }

    pub fn connect<T>(&mut self)
    where
        P: Outbox<T>,
    {
        Outbox::<T>::connect(&mut self.port);
    }
}
