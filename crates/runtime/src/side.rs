//! The work of a side process (master or slave): keep the newest valid
//! sample from the peer, step the device on each cycle, publish its output,
//! stream its telemetry row.

use protocol::{Counters, Hop, ProcState, Wire};
use rt::Clock;
use telemetry::Hist;
use telemetry::hist::{HistDump, MAX_E2E_NS};
use telemetry::ring::Producer;
use telemetry::tap::StepRow;
use teleop::Device;

use crate::RuntimeError;
use crate::codec::{FromWire, ToWire};
use crate::control::Start;
use crate::device::HardwareIo;
use crate::lanes::{RxLane, TxLane};
use crate::port::{Inbox, Outbox};
use crate::process_loop::{Ctx, Work};

type RxOf<D> = <<D as Device>::In as FromWire>::Wire;
type TxOf<D> = <<D as Device>::Out as ToWire>::Wire;

/// A side: one device, one input hop, one output hop.
pub struct Side<D: Device, I, O>
where
    D::In: FromWire,
    D::Out: ToWire,
{
    dev: D,
    pub rx: RxLane<RxOf<D>, I>,
    pub tx: TxLane<O>,
    pc_mode: u32,
    /// Peer's send time → this side's use of the sample.
    pub e2e: Hist,
    /// Round trip measured on this side's clock alone, from the peer's echo
    /// of this side's newest sample (feedback echoes the command): receive
    /// time − the echoed send stamp − the peer's hold time. Across hosts it
    /// needs no clock synchronisation.
    pub round_trip: Hist,
    rows: Option<Producer<StepRow<D::Row>>>,
    newest: Option<RxOf<D>>,
    /// The newest sample received ever: (seq, its send stamp, our receive time),
    /// echoed back in our outputs.
    last_in: Option<(u64, u64, u64)>,
    pub watchdog_trips: u64,
    tripped: bool,
}

impl<D, I, O> std::fmt::Debug for Side<D, I, O>
where
    D: Device,
    D::In: FromWire,
    D::Out: ToWire,
{
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Side")
            .field("watchdog_trips", &self.watchdog_trips)
            .finish_non_exhaustive()
    }
}

/// What a side is built from.
#[derive(Debug)]
pub struct SidePorts<I, O> {
    pub rx: I,
    pub rx_hop: Hop,
    pub rx_seq_capacity: u64,
    pub tx: O,
    pub tx_hop: Hop,
    pub tx_seq_capacity: u64,
}

impl<D, I, O> Side<D, I, O>
where
    D: Device,
    D::In: FromWire,
    D::Out: ToWire,
    I: Inbox<RxOf<D>>,
    O: Outbox<TxOf<D>>,
{
    /// `rows`: the telemetry ring's producing end (None: rows not kept).
    pub fn new(
        dev: D,
        ports: SidePorts<I, O>,
        pc_mode: u32,
        e2e_name: &str,
        rows: Option<Producer<StepRow<D::Row>>>,
    ) -> Result<Self, RuntimeError> {
        Ok(Self {
            dev,
            rx: RxLane::new(ports.rx, ports.rx_hop, ports.rx_seq_capacity)?,
            tx: TxLane::new(ports.tx, ports.tx_hop, ports.tx_seq_capacity),
            pc_mode,
            e2e: Hist::new(e2e_name, MAX_E2E_NS)?,
            round_trip: Hist::new("round_trip", MAX_E2E_NS)?,
            rows,
            newest: None,
            last_in: None,
            watchdog_trips: 0,
            tripped: false,
        })
    }

    pub fn device(&self) -> &D {
        &self.dev
    }

    pub fn device_mut(&mut self) -> &mut D {
        &mut self.dev
    }

    pub fn e2e_dump(&self) -> HistDump {
        HistDump::of(self.e2e.cum())
    }

    /// The round trip measured from echoes, if the peer echoes (feedback does).
    pub fn round_trip_dump(&self) -> Option<HistDump> {
        (self.round_trip.cum().count() > 0).then(|| HistDump::of(self.round_trip.cum()))
    }

    /// Rows the ring refused (it was full).
    pub fn rows_dropped(&self) -> u64 {
        self.rows.as_ref().map_or(0, |r| r.dropped())
    }
}

impl<D, I, O> Work for Side<D, I, O>
where
    D: Device + HardwareIo,
    D::In: FromWire,
    D::Out: ToWire,
    I: Inbox<RxOf<D>>,
    O: Outbox<TxOf<D>>,
{
    fn on_start(&mut self, _start: &Start, now_ns: u64) {
        let (newest, last_in) = (&mut self.newest, &mut self.last_in);
        self.rx.drain_backlog(now_ns, |v| {
            *last_in = Some((v.seq(), v.t_send_ns(), now_ns));
            *newest = Some(v);
        });
    }

    #[inline]
    fn on_wake<C: Clock>(&mut self, ctx: &mut Ctx<'_, C>) {
        let (newest, last_in, rtt) = (&mut self.newest, &mut self.last_in, &mut self.round_trip);
        let rx_ns = ctx.woke_ns;
        self.rx.drain(rx_ns, |v| {
            if let Some((_, t_send, hold)) = v.echo() {
                rtt.record(rx_ns.saturating_sub(t_send).saturating_sub(hold));
            }
            *last_in = Some((v.seq(), v.t_send_ns(), rx_ns));
            *newest = Some(v);
        });
        let Some(step) = ctx.step else {
            return;
        };
        let received = self.newest.take();
        if let Some(v) = &received {
            self.e2e.record(ctx.woke_ns.saturating_sub(v.t_send_ns()));
        }
        let input = received.as_ref().map(D::In::from_wire);
        let (row, out) = self.dev.step(step.t_s, step.dt_s, input.as_ref());
        if let Some(r) = self.rows.as_mut() {
            // A full ring counts the row as dropped; the loop never waits.
            r.push(StepRow {
                wake_ns: ctx.woke_ns,
                index: step.index,
                row,
            });
        }
        if out.watchdog() && !self.tripped {
            self.watchdog_trips += 1;
        }
        self.tripped = out.watchdog();
        let mut sample = out.to_wire(self.pc_mode);
        // The step index, not a per-process counter: a restarted process
        // continues the sequence, so receivers never see it go backwards.
        let t_send = ctx.clock.now_ns();
        sample.stamp_send(step.index + 1, t_send, out.flags());
        if let Some((seq, t, rx)) = self.last_in {
            sample.stamp_echo(seq, t, t_send.saturating_sub(rx));
        }
        self.tx.send(sample);
    }

    fn state(&self) -> ProcState {
        if self.tripped {
            ProcState::SafeState
        } else {
            ProcState::Running
        }
    }

    fn rejected(&self) -> u64 {
        self.rx.rejected() + self.dev.hardware_rejected()
    }

    #[inline]
    fn counters(&self) -> Counters {
        let mut c = Counters::default();
        c.sent.insert(self.tx.stats.hop, self.tx.stats.sent);
        c.received.insert(self.rx.stats.hop, self.rx.counts());
        c
    }

    fn hists_mut(&mut self) -> Vec<&mut Hist> {
        vec![self.rx.latency_mut(), &mut self.e2e, &mut self.round_trip]
    }

    fn connect(&mut self) {
        self.rx.connect();
        self.tx.connect::<TxOf<D>>();
        self.dev.connect_hardware();
    }
}
