//! The work of the shim: the delay/loss link between the sides, as two
//! instances of one [`LinkDirection`] (commands forward, feedback backward),
//! each running the simulator's own link model. Every accepted sample gets
//! one `on_send` decision, in arrival order, with its sender's send time
//! relative to the run start, waits in a pre-allocated delay line, and is
//! republished at its due time (the loop wakes for it between ticks and
//! spins the last stretch, so it leaves within about a microsecond).

use link::{DelayLine, LinkModel, LinkParams, Verdict};
use protocol::{Counters, LinkCounts, ProcState, Wire};
use results::result::{LinkRecord, ShimRecord};
use results::seqfile::{Direction, LinkSeq};
use rt::Clock;
use telemetry::Hist;
use telemetry::hist::{HistDump, MAX_LATENCY_NS};
use telemetry::seqmap::{SeqMap, SeqSet};

use crate::RuntimeError;
use crate::control::Start;
use crate::lanes::{RxLane, TxLane};
use crate::port::{Inbox, Outbox};
use crate::process_loop::{Ctx, Work};

/// The link model and delay line of one direction, with what it did to
/// each sequence number.
struct Link<T: Copy> {
    params: LinkParams,
    model: LinkModel,
    line: DelayLine<T>,
    /// Accepted by the validator and given to the model.
    offered: SeqMap,
    /// Lost by the model's verdict.
    lost: SeqMap,
    /// Refused by the full delay line.
    overflow: SeqMap,
}

impl<T: Wire> Link<T> {
    /// One sample into the model and, unless lost, the delay line.
    #[inline]
    fn offer(&mut self, mut v: T, rx_ns: u64, t0: u64) {
        v.stamp_shim_rx(rx_ns);
        let t_rel = v.t_send_ns().saturating_sub(t0);
        self.offered.mark(v.seq());
        match self.model.on_send(v.seq(), t_rel) {
            Verdict::Deliver {
                at_ns,
                requested_delay_ns,
            } => {
                // A full line counts the overflow itself.
                if self
                    .line
                    .push(v.seq(), t_rel, at_ns, requested_delay_ns, v)
                    .is_err()
                {
                    self.overflow.mark(v.seq());
                }
            }
            Verdict::Lost => {
                self.line.record_lost();
                self.lost.mark(v.seq());
            }
        }
    }
}

/// One direction of the link: in from a side, through the model and the
/// delay line, out to the other side.
pub struct LinkDirection<T: Wire, I, O> {
    pub direction: Direction,
    pub rx: RxLane<T, I>,
    pub tx: TxLane<O>,
    link: Link<T>,
    /// Applied delay (tx − sender's send) − the delay the model asked for.
    pub delay_error: Hist,
    /// tx − the release time the delay line scheduled.
    pub lateness: Hist,
}

impl<T: Wire, I, O> std::fmt::Debug for LinkDirection<T, I, O> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LinkDirection")
            .field("direction", &self.direction)
            .finish_non_exhaustive()
    }
}

impl<T: Wire, I: Inbox<T>, O: Outbox<T>> LinkDirection<T, I, O> {
    /// `stream`: the seed stream of this direction's draws
    /// (`link::FORWARD_STREAM` / `BACKWARD_STREAM`, as the simulator uses).
    pub fn new(
        direction: Direction,
        (rx, tx): (I, O),
        params: &LinkParams,
        seed: u64,
        stream: u64,
        seq_capacity: u64,
    ) -> Result<Self, RuntimeError> {
        let (hop_in, hop_out) = direction.hops();
        let name = direction.name();
        Ok(Self {
            direction,
            rx: RxLane::new(rx, hop_in, seq_capacity)?,
            tx: TxLane::new(tx, hop_out, seq_capacity),
            link: Link {
                params: params.clone(),
                model: LinkModel::new(params, seed, stream)?,
                line: DelayLine::new(params),
                offered: SeqMap::new(seq_capacity),
                lost: SeqMap::new(seq_capacity),
                overflow: SeqMap::new(seq_capacity),
            },
            delay_error: Hist::new(&format!("{name}_delay_error"), MAX_LATENCY_NS)?,
            lateness: Hist::new(&format!("{name}_release_lateness"), MAX_LATENCY_NS)?,
        })
    }

    /// The samples queued before the first wake, into the link.
    fn take_backlog(&mut self, now_ns: u64, t0: u64) {
        let link = &mut self.link;
        self.rx.drain_backlog(now_ns, |v| link.offer(v, now_ns, t0));
    }

    /// Every sample that arrived, into the link.
    #[inline]
    fn accept(&mut self, rx_ns: u64, t0: u64) {
        let link = &mut self.link;
        self.rx.drain(rx_ns, |v| link.offer(v, rx_ns, t0));
    }

    /// Publishes every sample now due.
    #[inline]
    fn release<C: Clock>(&mut self, clock: &mut C, t0: u64) {
        let now_rel = clock.now_ns().saturating_sub(t0);
        while let Some(d) = self.link.line.pop_due(now_rel) {
            let mut v = d.item;
            let tx = clock.now_ns();
            v.stamp_shim_tx(tx, d.requested_delay_ns);
            let applied = tx.saturating_sub(v.t_send_ns());
            self.delay_error
                .record(applied.saturating_sub(d.requested_delay_ns));
            self.lateness
                .record(tx.saturating_sub(t0.saturating_add(d.released_at_tick_ns)));
            self.tx.send(v);
        }
    }

    fn next_due_ns(&self, t0: u64) -> Option<u64> {
        self.link.line.next_due_ns().map(|d| t0.saturating_add(d))
    }

    /// After the loop: drains the line (nothing is published) to learn
    /// which seqs were still in flight. With a relay the drain supersedes
    /// some of them instead; those are counted, not identified.
    pub fn finish(&mut self) -> (LinkSeq, LinkRecord) {
        let l = &mut self.link;
        let stats = l.line.stats();
        let mut held = Vec::with_capacity(l.line.len());
        while let Some(d) = l.line.pop_due(u64::MAX) {
            held.push(d.seq);
        }
        let in_flight_unidentified = stats.in_flight.saturating_sub(held.len() as u64);
        let seq = LinkSeq {
            direction: self.direction,
            reorder: l.params.reorder,
            offered: l.offered.to_set(),
            lost: l.lost.to_set(),
            overflow: l.overflow.to_set(),
            in_flight_at_stop: SeqSet::from_seqs(held),
            policy_dropped: stats.dropped_late + stats.superseded,
            in_flight_unidentified,
        };
        (seq, LinkRecord::from(stats))
    }

    /// This direction's hops and link, into `c`.
    #[inline]
    fn add_counters(&self, c: &mut Counters) {
        let l = &self.link;
        c.sent.insert(self.tx.stats.hop, self.tx.stats.sent);
        c.received.insert(self.rx.stats.hop, self.rx.counts());
        c.insert_link(
            self.direction,
            LinkCounts {
                offered: l.offered.count(),
                lost: l.lost.count(),
                overflow: l.overflow.count(),
                in_flight: l.line.len() as u64,
            },
        );
    }
}

/// The shim's work: both directions.
pub struct Shim<C1: Wire, C2: Wire, I1, O1, I2, O2> {
    pub forward: LinkDirection<C1, I1, O1>,
    pub backward: LinkDirection<C2, I2, O2>,
}

impl<C1: Wire, C2: Wire, I1, O1, I2, O2> std::fmt::Debug for Shim<C1, C2, I1, O1, I2, O2> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Shim").finish_non_exhaustive()
    }
}

impl<C1, C2, I1, O1, I2, O2> Shim<C1, C2, I1, O1, I2, O2>
where
    C1: Wire,
    C2: Wire,
    I1: Inbox<C1>,
    O1: Outbox<C1>,
    I2: Inbox<C2>,
    O2: Outbox<C2>,
{
    /// The shim's results after the loop (drains both lines).
    pub fn finish(&mut self) -> (Vec<LinkSeq>, ShimRecord) {
        let (fs, fr) = self.forward.finish();
        let (bs, br) = self.backward.finish();
        let late = HistDump::merge(&[
            &HistDump::of(self.forward.lateness.cum()),
            &HistDump::of(self.backward.lateness.cum()),
        ])
        .ok()
        .flatten()
        .unwrap_or_default();
        let rec = ShimRecord {
            forward: fr,
            backward: br,
            delay_error_forward: HistDump::of(self.forward.delay_error.cum()),
            delay_error_backward: HistDump::of(self.backward.delay_error.cum()),
            release_lateness: HistDump {
                name: "release_lateness".into(),
                ..late
            },
        };
        (vec![fs, bs], rec)
    }
}

impl<C1, C2, I1, O1, I2, O2> Work for Shim<C1, C2, I1, O1, I2, O2>
where
    C1: Wire,
    C2: Wire,
    I1: Inbox<C1>,
    O1: Outbox<C1>,
    I2: Inbox<C2>,
    O2: Outbox<C2>,
{
    fn on_start(&mut self, start: &Start, now_ns: u64) {
        self.forward.take_backlog(now_ns, start.start_at_ns);
        self.backward.take_backlog(now_ns, start.start_at_ns);
    }

    #[inline]
    fn on_wake<C: Clock>(&mut self, ctx: &mut Ctx<'_, C>) {
        let t0 = ctx.start_at_ns;
        self.forward.accept(ctx.woke_ns, t0);
        self.backward.accept(ctx.woke_ns, t0);
        self.forward.release(ctx.clock, t0);
        self.backward.release(ctx.clock, t0);
    }

    fn next_event_ns(&self, start_at_ns: u64) -> Option<u64> {
        match (
            self.forward.next_due_ns(start_at_ns),
            self.backward.next_due_ns(start_at_ns),
        ) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        }
    }

    fn state(&self) -> ProcState {
        ProcState::Running
    }

    fn rejected(&self) -> u64 {
        self.forward.rx.rejected() + self.backward.rx.rejected()
    }

    #[inline]
    fn counters(&self) -> Counters {
        let mut c = Counters::default();
        self.forward.add_counters(&mut c);
        self.backward.add_counters(&mut c);
        c
    }

    fn hists_mut(&mut self) -> Vec<&mut Hist> {
        let (f, b) = (&mut self.forward, &mut self.backward);
        vec![
            f.rx.stats.latency_mut(),
            b.rx.stats.latency_mut(),
            &mut f.delay_error,
            &mut b.delay_error,
            &mut f.lateness,
            &mut b.lateness,
        ]
    }

    fn connect(&mut self) {
        self.forward.rx.connect();
        self.forward.tx.connect::<C1>();
        self.backward.rx.connect();
        self.backward.tx.connect::<C2>();
    }
}
