//! `telepass master`: the 1 kHz loop. Each cycle: take the newest valid
//! feedback (draining the subscriber), step the master side (operator,
//! wheel, master passivity controller), publish a command sample.

use config::Experiment;
use iceoryx2::port::update_connections::UpdateConnections;
use protocol::{CommandSample, FeedbackSample, Hop, ProcState, Role, sample_flags};
use rt::PeriodicTimer;
use teleop::{FeedbackIn, MasterRow, MasterSide};

use crate::common::{self, RowBuf, Steady};
use crate::device::{MasterDevice, wire_mode};
use crate::live::Live;
use crate::ports::{Ctl, publish};
use crate::result::ProcessResult;
use crate::seqfile::SeqFile;
use crate::side_io::SideIo;
use crate::stats::LoopRecorder;
use crate::{ProcessOpts, RuntimeError, signals};

/// Cycles before the steady-state window opens (0.5 s at 1 kHz).
const WARMUP_CYCLES: u64 = 500;

/// Runs the master process with the simulated wheel and operator.
pub fn run(exp: &Experiment, opts: &ProcessOpts) -> Result<ProcessResult, RuntimeError> {
    run_with(exp, opts, MasterSide::new(exp, opts.pc)?)
}

/// Runs the master process over any [`MasterDevice`].
pub fn run_with<D: MasterDevice>(
    exp: &Experiment,
    opts: &ProcessOpts,
    mut dev: D,
) -> Result<ProcessResult, RuntimeError> {
    let role = Role::Master;
    let setup = common::begin(role, opts)?;
    let ns = opts.namespace.as_str();
    let period = common::period_ns(exp.master_hz)?;
    let period_s = period as f64 * 1e-9;
    let io: SideIo<CommandSample, FeedbackSample> = SideIo::open(
        &setup.node,
        ns,
        Hop::MasterToShim,
        Hop::ShimToMaster,
        exp.master_hz,
        exp.slave_hz,
        opts.duration_s,
        "feedback_e2e",
    )?;
    let mut ctl = Ctl::open(&setup.node, ns, role, exp.runtime.heartbeat_hz)?;

    // Everything the loop touches is allocated and written here.
    let mut rows = RowBuf::<MasterRow>::new(common::row_capacity(
        opts.duration_s,
        exp.master_hz,
        opts.write_rows,
    ));
    let mut timing = LoopRecorder::new("master")?;
    let SideIo {
        tx_pub: cmd_pub,
        rx_sub: fb_sub,
        mut rx,
        mut tx,
        mut tx_seq,
        mut e2e,
    } = io;
    let live = {
        let [w, x, p] = timing.hists_mut();
        let names = counter_names(&["master_to_shim"], &["shim_to_master"]);
        Live::start(
            opts,
            "master",
            &mut [w, x, p, rx.latency_mut(), &mut e2e],
            &names,
        )?
    };
    // After the live writer exists: it must not inherit the loop's priority.
    let realtime = common::apply_rt(role, exp);
    ctl.flags = rt_flags(&realtime);

    let default_ns = (opts.duration_s.max(0.0) * 1e9) as u64;
    let (start, _leader) =
        ctl.wait_for_start(&setup.node, opts, default_ns, exp.runtime.startup_timeout_s)?;
    // Every peer was ready (its ports exist): connect now, in the start's
    // lead time, so the first cycles do not map the peers' shared memory.
    let _ = cmd_pub.update_connections();
    let _ = fb_sub.update_connections();
    let wall_start = common::wall_time_of(start.start_at_ns);
    live.started(start.start_at_ns);
    let n_total = start.duration_ns / period;
    let k0 = join_index(start.start_at_ns, period, rt::now_ns());
    let mut timer = PeriodicTimer::start_at(
        start.start_at_ns + k0 * period,
        period,
        common::overrun_policy(exp),
    );
    let mut steady = Steady::new(WARMUP_CYCLES);
    let pc_mode = wire_mode(opts.pc);
    let mut prev_k: Option<u64> = None;
    let mut stopped_by = "duration";
    let mut trips = 0u64;
    let mut tripped = false;
    // Samples queued while this process was starting (a restart joining a
    // run in progress) waited for the process, not for IPC: validate them,
    // keep the newest, leave them out of the latency histogram.
    let mut carry: Option<FeedbackSample> = None;
    while let Ok(Some(s)) = fb_sub.receive() {
        let v = *s.payload();
        drop(s);
        rx.on_receive(v.seq);
        if rx.validator.check_feedback(&v, &rx.limits).is_ok() {
            carry = Some(v);
        }
    }

    loop {
        let tick = timer.wait();
        let k = k0 + tick.grid_index;
        if k >= n_total {
            break;
        }
        if signals::stop_requested() {
            stopped_by = "signal";
            break;
        }
        steady.on_cycle(tick.cycle, opts.alloc);
        live.tick();
        timing.on_wake(tick.deadline_ns, tick.woke_ns, tick.missed);

        let mut newest: Option<FeedbackSample> = carry.take();
        loop {
            match fb_sub.receive() {
                Ok(Some(s)) => {
                    let v = *s.payload();
                    drop(s);
                    rx.on_receive(v.seq);
                    if rx.validator.check_feedback(&v, &rx.limits).is_ok() {
                        rx.record_latency(tick.woke_ns, tx_stamp(v.shim_tx_ns, v.t_send_ns));
                        newest = Some(v);
                    }
                }
                Ok(None) => break,
                Err(_) => {
                    rx.receive_errors += 1;
                    break;
                }
            }
        }
        if let Some(v) = &newest {
            e2e.record(tick.woke_ns.saturating_sub(v.t_send_ns));
        }
        let feedback = newest.map(|v| FeedbackIn {
            f_s_lbf: v.f_s_lbf,
            energy_in_j: v.energy_in_j,
        });
        let dt_s = prev_k.map_or(period_s, |p| (k - p) as f64 * period_s);
        prev_k = Some(k);
        let (row, out) = dev.step(k as f64 * period_s, dt_s, feedback.as_ref());
        rows.push(row);
        if out.watchdog && !tripped {
            trips += 1;
        }
        tripped = out.watchdog;

        let mut flags = 0;
        if out.watchdog {
            flags |= sample_flags::WATCHDOG | sample_flags::SAFE_STATE;
        }
        if row.pc_active != 0 {
            flags |= sample_flags::PC_ACTIVE;
        }
        let sample = CommandSample {
            // The grid index, not a per-process counter: a restarted master
            // continues the sequence, so receivers never see it go backwards.
            seq: k + 1,
            t_send_ns: rt::now_ns(),
            x_m_rad: out.x_m_rad,
            v_m_rad_s: out.v_m_rad_s,
            energy_in_j: out.energy_in_j,
            shim_rx_ns: 0,
            shim_tx_ns: 0,
            requested_delay_ns: 0,
            pc_mode,
            flags,
        };
        if steady.ipc(|| publish(&cmd_pub, sample)) {
            tx.sent += 1;
            tx_seq.mark(sample.seq);
        } else {
            tx.send_errors += 1;
        }

        let now = rt::now_ns();
        if ctl.due(now) {
            let state = if out.watchdog {
                ProcState::SafeState
            } else {
                ProcState::Running
            };
            let rejected = rx.validator.counts().total();
            let (cycles, missed) = (timing.cycles(), timing.missed());
            steady.ipc(|| ctl.beat_now(now, state, cycles, missed, rejected));
            if ctl.stop_commanded() {
                stopped_by = "control";
            }
        }
        timing.on_done(tick.woke_ns, rt::now_ns());
        live.set_all(&[
            timing.cycles(),
            timing.missed(),
            rx.validator.counts().total(),
            tx.sent,
            rx.received,
            rx.seen.duplicates(),
            rx.seen.reordered(),
        ]);
        if stopped_by == "control" {
            break;
        }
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

    let loop_timing = timing.dump();
    let mut result = ProcessResult {
        role: "master".into(),
        pid: std::process::id(),
        incarnation: opts.incarnation,
        run_id: start.run_id,
        pc: opts.pc.name().into(),
        namespace: opts.namespace.clone(),
        start_at_ns: start.start_at_ns,
        duration_ns: start.duration_ns,
        joined_at_s: k0 as f64 * period_s,
        last_step_t_s: prev_k.map_or(0.0, |k| k as f64 * period_s),
        stopped_by: stopped_by.into(),
        cleaned_dead_nodes: setup.cleaned,
        realtime,
        loop_timing,
        rx: vec![rx.dump()],
        tx: vec![tx],
        e2e: Some(crate::stats::HistDump::of(e2e.cum())),
        shim: None,
        steady_state_cycles: ss_cycles,
        steady_state_allocs: ss_allocs,
        steady_state_ipc_allocs: ss_ipc,
        steady_state_system_allocs: ss_system,
        steady_state_minor_faults: ss_faults,
        rows_file: None,
        rows: 0,
        rows_dropped: rows.dropped,
        watchdog_trips: trips,
        wall_start_unix_s: common::unix_s(wall_start),
    };
    let seqs = SeqFile {
        role: "master".into(),
        incarnation: opts.incarnation,
        pid: std::process::id(),
        tx: vec![tx_seq.dump(Hop::MasterToShim.name())],
        rx: vec![rx.seen.dump(Hop::ShimToMaster.name())],
        link: Vec::new(),
        live: live_end,
    };
    let [w, x, p] = timing.hists();
    let hists = [w, x, p, rx.latency(), e2e.cum()];
    crate::finish::write_all(
        opts,
        &mut result,
        wall_start,
        Some(rows.into_rows()),
        &hists,
        &seqs,
    )?;
    Ok(result)
}

/// Live counter names, in the order the loops store them: cycles, missed
/// deadlines, rejected, then per sent hop `<hop>_sent`, then per received
/// hop `<hop>_received`, `<hop>_duplicates`, `<hop>_reordered`.
pub(crate) fn counter_names(tx_hops: &[&str], rx_hops: &[&str]) -> Vec<String> {
    let mut v: Vec<String> = ["cycles", "missed_deadlines", "rejected"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    for h in tx_hops {
        v.push(format!("{h}_sent"));
    }
    for h in rx_hops {
        for what in ["received", "duplicates", "reordered"] {
            v.push(format!("{h}_{what}"));
        }
    }
    v
}

/// First grid index whose deadline is at least 2 ms after `now_ns`: 0 for a
/// process that is ready before the start, later for one joining a run in
/// progress (after a restart).
pub(crate) fn join_index(start_at_ns: u64, period_ns: u64, now_ns: u64) -> u64 {
    let earliest = now_ns + 2_000_000;
    if earliest <= start_at_ns {
        0
    } else {
        (earliest - start_at_ns).div_ceil(period_ns)
    }
}

/// The stamp of a sample's last transmission: the shim's, or the sender's
/// when it came directly (no shim).
#[inline]
pub(crate) fn tx_stamp(shim_tx_ns: u64, t_send_ns: u64) -> u64 {
    if shim_tx_ns != 0 {
        shim_tx_ns
    } else {
        t_send_ns
    }
}

pub(crate) fn rt_flags(r: &crate::result::RtRecord) -> u32 {
    let mut f = 0;
    if r.policy == "SCHED_FIFO" {
        f |= protocol::status_flags::SCHED_FIFO;
    }
    if r.mlockall {
        f |= protocol::status_flags::MEMORY_LOCKED;
    }
    f
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn join_index_is_zero_before_start_and_on_grid_after() {
        let ms = 1_000_000;
        assert_eq!(join_index(100 * ms, ms, 50 * ms), 0);
        assert_eq!(join_index(100 * ms, ms, 98 * ms), 0);
        // 0.5 ms past start: first deadline ≥ 2.5 ms after start is index 3.
        assert_eq!(join_index(100 * ms, ms, 100 * ms + ms / 2), 3);
        assert_eq!(join_index(0, 200 * ms, 1000 * ms), 6);
        assert_eq!(tx_stamp(0, 7), 7);
        assert_eq!(tx_stamp(9, 7), 9);
    }
}
