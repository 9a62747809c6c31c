//! The two ends of a hop as the loops use them: the one receive path
//! (drain, count, validate, measure) and the one send path (publish,
//! count, mark the sequence number), whatever the sample type and port.

use protocol::{Hop, Limits, Validator, Wire};
use record::hist::Hist;
use record::hops::{HopRx, HopTx, RxStats};
use record::seqmap::SeqMap;

use crate::RuntimeError;
use crate::port::{Inbox, Outbox};
use crate::steady::Steady;

/// The receiving end of one hop.
#[derive(Debug)]
pub struct RxLane<T, P> {
    port: P,
    pub validator: Validator,
    pub limits: Limits,
    pub stats: RxStats,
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
            _t: core::marker::PhantomData,
        })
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
                    if v.validate(&mut self.validator, &self.limits).is_ok() {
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

    /// As [`drain`](Self::drain) for the samples found at the start: they
    /// waited for this process, not for IPC, so no latency is recorded.
    pub fn drain_backlog(&mut self, mut accept: impl FnMut(T)) {
        while let Ok(Some(v)) = self.port.receive() {
            self.stats.on_receive(v.seq());
            if v.validate(&mut self.validator, &self.limits).is_ok() {
                accept(v);
            }
        }
    }

    pub fn rejected(&self) -> u64 {
        self.validator.counts().total()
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
}

impl<P> TxLane<P> {
    pub fn new(port: P, hop: Hop, seq_capacity: u64) -> Self {
        Self {
            port,
            stats: HopTx::new(hop),
            sent: SeqMap::new(seq_capacity),
        }
    }

    /// Publishes `v`, booking iceoryx2's own allocation apart from ours.
    #[inline]
    pub fn send<T: Wire>(&mut self, v: T, steady: &mut Steady) -> bool
    where
        P: Outbox<T>,
    {
        let port = &mut self.port;
        if steady.ipc(|| port.publish(v)) {
            self.stats.sent += 1;
            self.sent.mark(v.seq());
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
