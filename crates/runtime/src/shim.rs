//! `telepass shim`: the delay/loss link between the two sides, running the
//! simulator's own link model. Each received sample gets one `on_send`
//! decision (in arrival order, with its sender's send time relative to the
//! run start), waits in a pre-allocated delay line, and is republished at
//! its due time.
//!
//! The loop sleeps (absolute `clock_nanosleep`) until the earlier of the next
//! release and the next poll tick (every [`POLL_NS`]), so a sample leaves
//! within the wake-up latency of its due time, not on the next tick.

use config::Experiment;
use iceoryx2::port::update_connections::UpdateConnections;
use link::{DelayLine, LinkModel, Verdict};
use protocol::{
    CommandSample, FeedbackSample, Hop, ProcState, Role, SERVICE_MASTER_TO_SHIM,
    SERVICE_SHIM_TO_MASTER, SERVICE_SHIM_TO_SLAVE, SERVICE_SLAVE_TO_SHIM, ServiceQos,
    open_publisher, open_subscriber,
};

use crate::common::{self, Steady};
use crate::master::rt_flags;
use crate::ports::{Ctl, Pub, Sub, publish};
use crate::result::{LinkRecord, ProcessResult, ShimRecord};
use crate::stats::{HistDump, HopTx, LoopRecorder, MAX_LATENCY_NS, RxHop, new_hist};
use crate::{ProcessOpts, RuntimeError, signals};

/// Poll period for new samples.
pub const POLL_NS: u64 = 200_000;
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
    let mut rx_fwd = RxHop::new(Hop::MasterToShim)?;
    let mut rx_bwd = RxHop::new(Hop::SlaveToShim)?;
    let mut tx_fwd = HopTx::new(Hop::ShimToSlave);
    let mut tx_bwd = HopTx::new(Hop::ShimToMaster);
    let mut err_fwd = new_hist("forward_delay_error", MAX_LATENCY_NS)?;
    let mut err_bwd = new_hist("backward_delay_error", MAX_LATENCY_NS)?;
    let mut lateness = new_hist("release_lateness", MAX_LATENCY_NS)?;
    let mut timing = LoopRecorder::new("shim")?;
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
        let mut target = next_poll;
        if let Some(d) = fwd_line.next_due_ns() {
            target = target.min(t0.saturating_add(d));
        }
        if let Some(d) = bwd_line.next_due_ns() {
            target = target.min(t0.saturating_add(d));
        }
        if rt::now_ns() < target {
            // EINTR is retried inside; another error only makes this wake early.
            let _ = rt::sleep_until_ns(target);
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
                    rx_fwd.received += 1;
                    if rx_fwd.validator.check_command(&v, &rx_fwd.limits).is_ok() {
                        v.shim_rx_ns = woke;
                        rx_fwd.record_latency(woke, v.t_send_ns);
                        let t_rel = v.t_send_ns.saturating_sub(t0);
                        match fwd_model.on_send(v.seq, t_rel) {
                            Verdict::Deliver {
                                at_ns,
                                requested_delay_ns,
                            } => {
                                // A full line counts the overflow itself.
                                let _ = fwd_line.push(v.seq, t_rel, at_ns, requested_delay_ns, v);
                            }
                            Verdict::Lost => fwd_line.record_lost(),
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
                    rx_bwd.received += 1;
                    if rx_bwd.validator.check_feedback(&v, &rx_bwd.limits).is_ok() {
                        v.shim_rx_ns = woke;
                        rx_bwd.record_latency(woke, v.t_send_ns);
                        let t_rel = v.t_send_ns.saturating_sub(t0);
                        match bwd_model.on_send(v.seq, t_rel) {
                            Verdict::Deliver {
                                at_ns,
                                requested_delay_ns,
                            } => {
                                let _ = bwd_line.push(v.seq, t_rel, at_ns, requested_delay_ns, v);
                            }
                            Verdict::Lost => bwd_line.record_lost(),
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
    }
    let (ss_cycles, ss_allocs, ss_ipc, ss_system, ss_faults) = steady.finish(opts.alloc);
    ctl.beat_now(
        rt::now_ns(),
        ProcState::Done,
        timing.cycles(),
        timing.missed(),
        0,
    );

    let run_end = rt::now_ns().min(end);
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
            forward: LinkRecord::from(fwd_line.stats()),
            backward: LinkRecord::from(bwd_line.stats()),
            delay_error_forward: HistDump::of(&err_fwd),
            delay_error_backward: HistDump::of(&err_bwd),
            release_lateness: HistDump::of(&lateness),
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
    let [w, x, p] = timing.hists();
    let hists = [
        w,
        x,
        p,
        rx_fwd.latency(),
        rx_bwd.latency(),
        &err_fwd,
        &err_bwd,
        &lateness,
    ];
    crate::finish::write_all::<teleop::MasterRow>(opts, &mut result, wall_start, None, &hists)?;
    Ok(result)
}
