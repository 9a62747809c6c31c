//! `telepass shim`: the delay/loss link between the two sides, running the
//! simulator's own link model. Each received sample gets one `on_send`
//! decision (in arrival order, with its sender's send time relative to the
//! run start), waits in a pre-allocated delay line, and is republished at
//! its due time.
//!
//! The loop sleeps (absolute `clock_nanosleep`) until the earlier of the next
//! release and the next poll tick (every [`POLL_NS`]); before a release it
//! wakes [`RELEASE_SPIN_NS`] early and spins, so a sample leaves on its due
//! time, not a timer wake-up latency later nor on the next tick.

use config::Experiment;
use iceoryx2::port::update_connections::UpdateConnections;
use link::{DelayLine, LinkModel, Verdict};
use protocol::{
    CommandSample, FeedbackSample, Hop, ProcState, Role, SERVICE_MASTER_TO_SHIM,
    SERVICE_SHIM_TO_MASTER, SERVICE_SHIM_TO_SLAVE, SERVICE_SLAVE_TO_SHIM, ServiceQos,
    open_publisher, open_subscriber,
};

use crate::common::{self, Steady};
use crate::live::Live;
use crate::master::counter_names;
use crate::master::rt_flags;
use crate::ports::{Ctl, Pub, Sub, publish};
use crate::result::{LinkRecord, ProcessResult, ShimRecord};
use crate::seqfile::{LinkSeq, SeqFile, reorder_name};
use crate::seqmap::{SeqMap, SeqSet};
use crate::stats::{Hist, HistDump, HopTx, LoopRecorder, MAX_LATENCY_NS, RxHop};
use crate::{ProcessOpts, RuntimeError, signals};

/// Poll period for new samples.
pub const POLL_NS: u64 = 200_000;
/// How long before a release the shim stops sleeping and spins. Timer
/// wake-ups on a stock kernel in a VM land 15-100 µs late (p50-p99); spinning
/// this window makes the release error the spin loop's (≈ 1 µs) instead, at
/// the cost of up to this much CPU per release on the shim's core.
pub const RELEASE_SPIN_NS: u64 = 100_000;
/// Wake-ups before the steady-state window opens (≈ 0.5 s of polling).
const WARMUP_WAKES: u64 = 2_500;

/// Runs the shim process.
pub fn run(exp: &Experiment, opts: &ProcessOpts) -> Result<ProcessResult, RuntimeError> {
    let role = Role::Shim;
    let setup = common::begin(role, opts)?;
    let ns = opts.namespace.as_str();
    let node = &setup.node;
    let fwd_in: Sub<CommandSample> =
        open_subscriber(node, ns, SERVICE_MASTER_TO_SHIM, &ServiceQos::DATA)?;
    let fwd_out: Pub<CommandSample> =
        open_publisher(node, ns, SERVICE_SHIM_TO_SLAVE, &ServiceQos::DATA)?;
    let bwd_in: Sub<FeedbackSample> =
        open_subscriber(node, ns, SERVICE_SLAVE_TO_SHIM, &ServiceQos::DATA)?;
    let bwd_out: Pub<FeedbackSample> =
        open_publisher(node, ns, SERVICE_SHIM_TO_MASTER, &ServiceQos::DATA)?;
    let mut ctl = Ctl::open(node, ns, role, exp.runtime.heartbeat_hz)?;

    // The simulator's streams: same seed and stream ⇒ same decisions.
    let mut fwd_model = LinkModel::new(&exp.link_forward, exp.seed, sim::engine::FORWARD_STREAM)?;
    let mut bwd_model = LinkModel::new(&exp.link_backward, exp.seed, sim::engine::BACKWARD_STREAM)?;
    let mut fwd_line: DelayLine<CommandSample> = DelayLine::new(&exp.link_forward);
    let mut bwd_line: DelayLine<FeedbackSample> = DelayLine::new(&exp.link_backward);
    let cap_fwd = SeqMap::capacity_for(opts.duration_s, exp.master_hz);
    let cap_bwd = SeqMap::capacity_for(opts.duration_s, exp.slave_hz);
    let mut rx_fwd = RxHop::new(Hop::MasterToShim, cap_fwd)?;
    let mut rx_bwd = RxHop::new(Hop::SlaveToShim, cap_bwd)?;
    let mut tx_fwd = HopTx::new(Hop::ShimToSlave);
    let mut tx_bwd = HopTx::new(Hop::ShimToMaster);
    let mut seq_fwd = DirSeq::new(cap_fwd);
    let mut seq_bwd = DirSeq::new(cap_bwd);
    let mut err_fwd = Hist::new("forward_delay_error", MAX_LATENCY_NS)?;
    let mut err_bwd = Hist::new("backward_delay_error", MAX_LATENCY_NS)?;
    let mut lateness = Hist::new("release_lateness", MAX_LATENCY_NS)?;
    let mut timing = LoopRecorder::new("shim")?;
    let live = {
        let [w, x, p] = timing.hists_mut();
        let mut names = counter_names(
            &["shim_to_slave", "shim_to_master"],
            &["master_to_shim", "slave_to_shim"],
        );
        for dir in ["forward", "backward"] {
            for what in ["offered", "lost", "overflow", "in_flight"] {
                names.push(format!("{dir}_{what}"));
            }
        }
        let (lf, lb) = (rx_fwd.latency_mut(), rx_bwd.latency_mut());
        let hists: &mut [&mut Hist] =
            &mut [w, x, p, lf, lb, &mut err_fwd, &mut err_bwd, &mut lateness];
        Live::start(opts, "shim", hists, &names)?
    };
    // After the live writer exists: it must not inherit the loop's priority.
    let realtime = common::apply_rt(role, exp);
    ctl.flags = rt_flags(&realtime);

    let default_ns = (opts.duration_s.max(0.0) * 1e9) as u64;
    let (start, _leader) =
        ctl.wait_for_start(node, opts, default_ns, exp.runtime.startup_timeout_s)?;
    // Every peer was ready (its ports exist): connect now, in the start's
    // lead time, so the first cycles do not map the peers' shared memory.
    let _ = fwd_in.update_connections();
    let _ = fwd_out.update_connections();
    let _ = bwd_in.update_connections();
    let _ = bwd_out.update_connections();
    let wall_start = common::wall_time_of(start.start_at_ns);
    live.started(start.start_at_ns);
    let t0 = start.start_at_ns;
    let end = t0.saturating_add(start.duration_ns);
    let joined = rt::now_ns().saturating_sub(t0);
    // The poll grid sits half a tick after the senders' grid: they publish
    // a few tens of µs after their deadlines, so polling on their grid
    // would find each sample just missed and hold it a whole tick.
    let poll0 = t0 + POLL_NS / 2;
    let mut next_poll = poll0 + joined.div_ceil(POLL_NS) * POLL_NS;
    let mut steady = Steady::new(WARMUP_WAKES);
    let mut stopped_by = "duration";

    loop {
        let release = [fwd_line.next_due_ns(), bwd_line.next_due_ns()]
            .into_iter()
            .flatten()
            .min()
            .map(|d| t0.saturating_add(d));
        let target = release.map_or(next_poll, |r| r.min(next_poll));
        if rt::now_ns() < target {
            if release == Some(target) {
                // A release: wake early and spin the rest, so the sample leaves
                // on its due time rather than one timer wake-up latency late.
                let _ = rt::sleep_until_ns(target.saturating_sub(RELEASE_SPIN_NS));
                while rt::now_ns() < target {
                    std::hint::spin_loop();
                }
            } else {
                // EINTR is retried inside; another error only makes this wake early.
                let _ = rt::sleep_until_ns(target);
            }
        }
        let woke = rt::now_ns();
        if woke >= end {
            break;
        }
        if signals::stop_requested() {
            stopped_by = "signal";
            break;
        }
        steady.on_cycle(timing.cycles(), opts.alloc);
        live.tick();
        let mut missed = 0;
        if woke >= next_poll {
            let k = woke.saturating_sub(poll0) / POLL_NS + 1;
            let next = poll0 + k * POLL_NS;
            missed = (next - next_poll) / POLL_NS - 1;
            next_poll = next;
        }
        timing.on_wake(target, woke, missed);

        loop {
            match fwd_in.receive() {
                Ok(Some(s)) => {
                    let mut v = *s.payload();
                    drop(s);
                    rx_fwd.on_receive(v.seq);
                    if rx_fwd.validator.check_command(&v, &rx_fwd.limits).is_ok() {
                        v.shim_rx_ns = woke;
                        rx_fwd.record_latency(woke, v.t_send_ns);
                        let t_rel = v.t_send_ns.saturating_sub(t0);
                        seq_fwd.offered.mark(v.seq);
                        match fwd_model.on_send(v.seq, t_rel) {
                            Verdict::Deliver {
                                at_ns,
                                requested_delay_ns,
                            } => {
                                // A full line counts the overflow itself.
                                if fwd_line
                                    .push(v.seq, t_rel, at_ns, requested_delay_ns, v)
                                    .is_err()
                                {
                                    seq_fwd.overflow.mark(v.seq);
                                }
                            }
                            Verdict::Lost => {
                                fwd_line.record_lost();
                                seq_fwd.lost.mark(v.seq);
                            }
                        }
                    }
                }
                Ok(None) => break,
                Err(_) => {
                    rx_fwd.receive_errors += 1;
                    break;
                }
            }
        }
        loop {
            match bwd_in.receive() {
                Ok(Some(s)) => {
                    let mut v = *s.payload();
                    drop(s);
                    rx_bwd.on_receive(v.seq);
                    if rx_bwd.validator.check_feedback(&v, &rx_bwd.limits).is_ok() {
                        v.shim_rx_ns = woke;
                        rx_bwd.record_latency(woke, v.t_send_ns);
                        let t_rel = v.t_send_ns.saturating_sub(t0);
                        seq_bwd.offered.mark(v.seq);
                        match bwd_model.on_send(v.seq, t_rel) {
                            Verdict::Deliver {
                                at_ns,
                                requested_delay_ns,
                            } => {
                                if bwd_line
                                    .push(v.seq, t_rel, at_ns, requested_delay_ns, v)
                                    .is_err()
                                {
                                    seq_bwd.overflow.mark(v.seq);
                                }
                            }
                            Verdict::Lost => {
                                bwd_line.record_lost();
                                seq_bwd.lost.mark(v.seq);
                            }
                        }
                    }
                }
                Ok(None) => break,
                Err(_) => {
                    rx_bwd.receive_errors += 1;
                    break;
                }
            }
        }

        let now_rel = rt::now_ns().saturating_sub(t0);
        while let Some(d) = fwd_line.pop_due(now_rel) {
            let mut v = d.item;
            v.shim_tx_ns = rt::now_ns();
            v.requested_delay_ns = d.requested_delay_ns;
            let applied = v.shim_tx_ns.saturating_sub(v.t_send_ns);
            err_fwd.record(applied.saturating_sub(d.requested_delay_ns));
            lateness.record(v.shim_tx_ns.saturating_sub(t0 + d.released_at_tick_ns));
            if steady.ipc(|| publish(&fwd_out, v)) {
                tx_fwd.sent += 1;
                seq_fwd.forwarded.mark(v.seq);
            } else {
                tx_fwd.send_errors += 1;
            }
        }
        while let Some(d) = bwd_line.pop_due(now_rel) {
            let mut v = d.item;
            v.shim_tx_ns = rt::now_ns();
            v.requested_delay_ns = d.requested_delay_ns;
            let applied = v.shim_tx_ns.saturating_sub(v.t_send_ns);
            err_bwd.record(applied.saturating_sub(d.requested_delay_ns));
            lateness.record(v.shim_tx_ns.saturating_sub(t0 + d.released_at_tick_ns));
            if steady.ipc(|| publish(&bwd_out, v)) {
                tx_bwd.sent += 1;
                seq_bwd.forwarded.mark(v.seq);
            } else {
                tx_bwd.send_errors += 1;
            }
        }

        let now = rt::now_ns();
        if ctl.due(now) {
            let rejected = rx_fwd.validator.counts().total() + rx_bwd.validator.counts().total();
            let (cycles, missed) = (timing.cycles(), timing.missed());
            steady.ipc(|| ctl.beat_now(now, ProcState::Running, cycles, missed, rejected));
            if ctl.stop_commanded() {
                stopped_by = "control";
                timing.on_done(woke, rt::now_ns());
                break;
            }
        }
        timing.on_done(woke, rt::now_ns());
        live.set_all(&[
            timing.cycles(),
            timing.missed(),
            rx_fwd.validator.counts().total() + rx_bwd.validator.counts().total(),
            tx_fwd.sent,
            tx_bwd.sent,
            rx_fwd.received,
            rx_fwd.seen.duplicates(),
            rx_fwd.seen.reordered(),
            rx_bwd.received,
            rx_bwd.seen.duplicates(),
            rx_bwd.seen.reordered(),
            seq_fwd.offered.count(),
            seq_fwd.lost.count(),
            seq_fwd.overflow.count(),
            fwd_line.len() as u64,
            seq_bwd.offered.count(),
            seq_bwd.lost.count(),
            seq_bwd.overflow.count(),
            bwd_line.len() as u64,
        ]);
    }
    let (ss_cycles, ss_allocs, ss_ipc, ss_system, ss_faults) = steady.finish(opts.alloc);
    let live_end = live.finish();
    ctl.beat_now(
        rt::now_ns(),
        ProcState::Done,
        timing.cycles(),
        timing.missed(),
        0,
    );

    let run_end = rt::now_ns().min(end);
    // The accounting as it stood at the stop, then what was still held.
    let (fwd_stats, bwd_stats) = (fwd_line.stats(), bwd_line.stats());
    let link = vec![
        seq_fwd.finish("forward", &exp.link_forward, &mut fwd_line, fwd_stats),
        seq_bwd.finish("backward", &exp.link_backward, &mut bwd_line, bwd_stats),
    ];
    let mut result = ProcessResult {
        role: "shim".into(),
        pid: std::process::id(),
        incarnation: opts.incarnation,
        run_id: start.run_id,
        pc: opts.pc.name().into(),
        namespace: opts.namespace.clone(),
        start_at_ns: t0,
        duration_ns: start.duration_ns,
        joined_at_s: joined as f64 * 1e-9,
        last_step_t_s: run_end.saturating_sub(t0) as f64 * 1e-9,
        stopped_by: stopped_by.into(),
        cleaned_dead_nodes: setup.cleaned,
        realtime,
        loop_timing: timing.dump(),
        rx: vec![rx_fwd.dump(), rx_bwd.dump()],
        tx: vec![tx_fwd, tx_bwd],
        e2e: None,
        shim: Some(ShimRecord {
            forward: LinkRecord::from(fwd_stats),
            backward: LinkRecord::from(bwd_stats),
            delay_error_forward: HistDump::of(err_fwd.cum()),
            delay_error_backward: HistDump::of(err_bwd.cum()),
            release_lateness: HistDump::of(lateness.cum()),
        }),
        steady_state_cycles: ss_cycles,
        steady_state_allocs: ss_allocs,
        steady_state_ipc_allocs: ss_ipc,
        steady_state_system_allocs: ss_system,
        steady_state_minor_faults: ss_faults,
        rows_file: None,
        rows: 0,
        rows_dropped: 0,
        watchdog_trips: 0,
        wall_start_unix_s: common::unix_s(wall_start),
    };
    let seqs = SeqFile {
        role: "shim".into(),
        incarnation: opts.incarnation,
        pid: std::process::id(),
        tx: vec![
            seq_fwd.forwarded.dump(Hop::ShimToSlave.name()),
            seq_bwd.forwarded.dump(Hop::ShimToMaster.name()),
        ],
        rx: vec![
            rx_fwd.seen.dump(Hop::MasterToShim.name()),
            rx_bwd.seen.dump(Hop::SlaveToShim.name()),
        ],
        link,
        live: live_end,
    };
    let [w, x, p] = timing.hists();
    let hists = [
        w,
        x,
        p,
        rx_fwd.latency(),
        rx_bwd.latency(),
        err_fwd.cum(),
        err_bwd.cum(),
        lateness.cum(),
    ];
    crate::finish::write_all::<teleop::MasterRow>(
        opts,
        &mut result,
        wall_start,
        None,
        &hists,
        &seqs,
    )?;
    Ok(result)
}

/// One direction's sequence numbers inside the shim.
struct DirSeq {
    offered: SeqMap,
    lost: SeqMap,
    overflow: SeqMap,
    forwarded: SeqMap,
}

impl DirSeq {
    fn new(capacity: u64) -> Self {
        Self {
            offered: SeqMap::new(capacity),
            lost: SeqMap::new(capacity),
            overflow: SeqMap::new(capacity),
            forwarded: SeqMap::new(capacity),
        }
    }

    /// After the loop: drains the line (nothing is published) to learn
    /// which seqs were still in flight. With a relay the drain supersedes
    /// some of them instead; those are counted, not identified.
    fn finish<T: Copy>(
        &self,
        direction: &str,
        params: &link::LinkParams,
        line: &mut DelayLine<T>,
        stats: link::LinkStats,
    ) -> LinkSeq {
        let mut held = Vec::with_capacity(line.len());
        while let Some(d) = line.pop_due(u64::MAX) {
            held.push(d.seq);
        }
        let in_flight_unidentified = stats.in_flight.saturating_sub(held.len() as u64);
        LinkSeq {
            direction: direction.into(),
            reorder: reorder_name(params.reorder).into(),
            offered: self.offered.to_set(),
            lost: self.lost.to_set(),
            overflow: self.overflow.to_set(),
            in_flight_at_stop: SeqSet::from_seqs(held),
            policy_dropped: stats.dropped_late + stats.superseded,
            in_flight_unidentified,
        }
    }
}
