//! `telepass slave`: the 5 Hz loop. Each step: take the newest valid
//! command, step the slave side (vehicle plant advanced from the previous
//! step, load cell, slave passivity controller), publish a feedback sample.
//!
//! Between steps the loop wakes every [`POLL_NS`] to drain its subscriber,
//! so a command's receive time (and so its IPC latency) is measured to
//! within 200 µs rather than one 200 ms period. Only the steps count as
//! cycles in the timing (wake-up latency is measured against the step's
//! deadline).

use config::Experiment;
use iceoryx2::port::update_connections::UpdateConnections;
use protocol::{CommandSample, FeedbackSample, Hop, ProcState, Role, sample_flags};
use rt::PeriodicTimer;
use teleop::{CommandIn, SlaveRow, SlaveSide};

use crate::common::{self, RowBuf, Steady};
use crate::device::{SlaveDevice, wire_mode};
use crate::live::Live;
use crate::master::{counter_names, join_index, rt_flags, tx_stamp};
use crate::ports::{Ctl, publish};
use crate::result::ProcessResult;
use crate::seqfile::SeqFile;
use crate::side_io::SideIo;
use crate::stats::{HistDump, LoopRecorder};
use crate::{ProcessOpts, RuntimeError, signals};

/// Subscriber poll period between steps.
pub const POLL_NS: u64 = 200_000;
/// Steps before the steady-state window opens.
const WARMUP_STEPS: u64 = 2;

/// Runs the slave process with the simulated vehicle.
pub fn run(exp: &Experiment, opts: &ProcessOpts) -> Result<ProcessResult, RuntimeError> {
    run_with(exp, opts, SlaveSide::new(exp, opts.pc)?)
}

/// Runs the slave process over any [`SlaveDevice`].
pub fn run_with<D: SlaveDevice>(
    exp: &Experiment,
    opts: &ProcessOpts,
    mut dev: D,
) -> Result<ProcessResult, RuntimeError> {
    let role = Role::Slave;
    let setup = common::begin(role, opts)?;
    let ns = opts.namespace.as_str();
    let step_ns = common::period_ns(exp.slave_hz)?;
    let step_s = step_ns as f64 * 1e-9;
    let poll_ns = if step_ns > POLL_NS && step_ns % POLL_NS == 0 {
        POLL_NS
    } else {
        step_ns
    };
    let ratio = step_ns / poll_ns;
    let io: SideIo<FeedbackSample, CommandSample> = SideIo::open(
        &setup.node,
        ns,
        Hop::SlaveToShim,
        Hop::ShimToSlave,
        exp.slave_hz,
        exp.master_hz,
        opts.duration_s,
        "command_e2e",
    )?;
    let mut ctl = Ctl::open(&setup.node, ns, role, exp.runtime.heartbeat_hz)?;

    let mut rows = RowBuf::<SlaveRow>::new(common::row_capacity(
        opts.duration_s,
        exp.slave_hz,
        opts.write_rows,
    ));
    let mut timing = LoopRecorder::new("slave")?;
    let SideIo {
        tx_pub: fb_pub,
        rx_sub: cmd_sub,
        mut rx,
        mut tx,
        mut tx_seq,
        mut e2e,
    } = io;
    let live = {
        let [w, x, p] = timing.hists_mut();
        let names = counter_names(&["slave_to_shim"], &["shim_to_slave"]);
        Live::start(
            opts,
            "slave",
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
    let _ = fb_pub.update_connections();
    let _ = cmd_sub.update_connections();
    let wall_start = common::wall_time_of(start.start_at_ns);
    live.started(start.start_at_ns);
    let n_steps = start.duration_ns / step_ns;
    let s0 = join_index(start.start_at_ns, step_ns, rt::now_ns());
    let mut timer = PeriodicTimer::start_at(
        start.start_at_ns + s0 * step_ns,
        poll_ns,
        common::overrun_policy(exp),
    );
    let mut steady = Steady::new(WARMUP_STEPS);
    let pc_mode = wire_mode(opts.pc);
    let mut last_step: Option<u64> = None;
    let mut pending: Option<CommandSample> = None;
    let mut stopped_by = "duration";
    let mut trips = 0u64;
    let mut tripped = false;
    // Commands queued while this process was starting (see the master).
    while let Ok(Some(sample)) = cmd_sub.receive() {
        let v = *sample.payload();
        drop(sample);
        rx.on_receive(v.seq);
        if rx.validator.check_command(&v, &rx.limits).is_ok() {
            pending = Some(v);
        }
    }

    loop {
        let tick = timer.wait();
        let s = (s0 * ratio + tick.grid_index) / ratio;
        if s >= n_steps {
            break;
        }
        if signals::stop_requested() {
            stopped_by = "signal";
            break;
        }
        live.tick();
        loop {
            match cmd_sub.receive() {
                Ok(Some(sample)) => {
                    let v = *sample.payload();
                    drop(sample);
                    rx.on_receive(v.seq);
                    if rx.validator.check_command(&v, &rx.limits).is_ok() {
                        rx.record_latency(tick.woke_ns, tx_stamp(v.shim_tx_ns, v.t_send_ns));
                        pending = Some(v);
                    }
                }
                Ok(None) => break,
                Err(_) => {
                    rx.receive_errors += 1;
                    break;
                }
            }
        }

        if last_step.is_none_or(|l| s > l) {
            steady.on_cycle(timing.cycles(), opts.alloc);
            let skipped = last_step.map_or(0, |l| s - l - 1);
            timing.on_wake(start.start_at_ns + s * step_ns, tick.woke_ns, skipped);
            let cmd = pending.take();
            if let Some(c) = &cmd {
                e2e.record(tick.woke_ns.saturating_sub(c.t_send_ns));
            }
            let command = cmd.map(|c| CommandIn {
                x_m_rad: c.x_m_rad,
                v_m_rad_s: c.v_m_rad_s,
                energy_in_j: c.energy_in_j,
            });
            let dt_s = last_step.map_or(step_s, |l| (s - l) as f64 * step_s);
            last_step = Some(s);
            let (row, out) = dev.step(s as f64 * step_s, dt_s, command.as_ref());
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
            let sample = FeedbackSample {
                seq: s + 1,
                t_send_ns: rt::now_ns(),
                f_s_lbf: out.f_s_lbf,
                x_a_rad: out.x_a_rad,
                x_sc_rad: out.x_sc_rad,
                energy_in_j: out.energy_in_j,
                shim_rx_ns: 0,
                shim_tx_ns: 0,
                requested_delay_ns: 0,
                pc_mode,
                flags,
            };
            if steady.ipc(|| publish(&fb_pub, sample)) {
                tx.sent += 1;
                tx_seq.mark(sample.seq);
            } else {
                tx.send_errors += 1;
            }
            timing.on_done(tick.woke_ns, rt::now_ns());
        }
        live.set_all(&[
            timing.cycles(),
            timing.missed(),
            rx.validator.counts().total(),
            tx.sent,
            rx.received,
            rx.seen.duplicates(),
            rx.seen.reordered(),
        ]);

        let now = rt::now_ns();
        if ctl.due(now) {
            let state = if tripped {
                ProcState::SafeState
            } else {
                ProcState::Running
            };
            let rejected = rx.validator.counts().total();
            let (cycles, missed) = (timing.cycles(), timing.missed());
            steady.ipc(|| ctl.beat_now(now, state, cycles, missed, rejected));
            if ctl.stop_commanded() {
                stopped_by = "control";
                break;
            }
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

    let mut result = ProcessResult {
        role: "slave".into(),
        pid: std::process::id(),
        incarnation: opts.incarnation,
        run_id: start.run_id,
        pc: opts.pc.name().into(),
        namespace: opts.namespace.clone(),
        start_at_ns: start.start_at_ns,
        duration_ns: start.duration_ns,
        joined_at_s: s0 as f64 * step_s,
        last_step_t_s: last_step.map_or(0.0, |s| s as f64 * step_s),
        stopped_by: stopped_by.into(),
        cleaned_dead_nodes: setup.cleaned,
        realtime,
        loop_timing: timing.dump(),
        rx: vec![rx.dump()],
        tx: vec![tx],
        e2e: Some(HistDump::of(e2e.cum())),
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
        role: "slave".into(),
        incarnation: opts.incarnation,
        pid: std::process::id(),
        tx: vec![tx_seq.dump(Hop::SlaveToShim.name())],
        rx: vec![rx.seen.dump(Hop::ShimToSlave.name())],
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
