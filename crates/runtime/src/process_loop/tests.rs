//! The loop body on a scripted clock and in-memory ports: overruns and
//! skipped deadlines, a watchdog that trips and recovers, a late join, a
//! stop on control, rogue samples, the slave's steps between polls, the
//! shim's releases, and the one definition of execution time.

#![allow(clippy::unwrap_used)]

use std::cell::{Cell, RefCell};
use std::rc::Rc;

use protocol::{CommandSample, FeedbackSample, ProcState, Wire};
use results::result::StopReason;
use rt::{Clock, ManualClock};
use telemetry::loop_timing::LoopRecorder;
use telemetry::ring::{Consumer, ring};
use telemetry::tap::StepRow;
use teleop::{MasterRow, MasterSide, SlaveRow};

use super::*;
use crate::ProcessOpts;
use crate::control::{ScriptedControl, Start};
use crate::mem::{FnInbox, MemInbox, MemOutbox, channel};
use crate::process::loop_spec;
use crate::side::Side;
use crate::testing::{self, T0, command, feedback, start};

const MS: u64 = 1_000_000;

/// A manual clock the test's scripted peers can read while the loop owns it.
#[derive(Debug, Clone)]
struct Shared(Rc<RefCell<ManualClock>>);

impl Shared {
    fn new(c: ManualClock) -> Self {
        Self(Rc::new(RefCell::new(c)))
    }
    fn now(&self) -> u64 {
        self.0.borrow().peek_ns()
    }
    fn push_latency(&self, ns: u64) {
        self.0.borrow_mut().push_latency(ns);
    }
}

impl Clock for Shared {
    fn now_ns(&mut self) -> u64 {
        self.0.borrow_mut().now_ns()
    }
    fn sleep_until_ns(&mut self, t: u64) -> bool {
        self.0.borrow_mut().sleep_until_ns(t)
    }
    fn sleep_spin_until_ns(&mut self, t: u64, spin: u64) -> bool {
        self.0.borrow_mut().sleep_spin_until_ns(t, spin)
    }
}

fn exp() -> config::Experiment {
    testing::experiment().unwrap()
}

fn opts() -> ProcessOpts {
    ProcessOpts {
        duration_s: 4.0,
        ..ProcessOpts::new(ptdpc::PcMode::Ptdpc, "unit", "/nonexistent")
    }
}

type MasterWork<F> = Side<MasterSide, FnInbox<F>, MemOutbox<CommandSample>>;

fn master_work<F: FnMut() -> Option<FeedbackSample>>(
    feed: F,
) -> (
    MasterWork<F>,
    MemInbox<CommandSample>,
    Consumer<StepRow<MasterRow>>,
) {
    let (tx, sent) = channel(8192);
    let (rows_tx, rows) = ring::<StepRow<MasterRow>>(8192);
    let ports = (FnInbox(feed), tx);
    let work = testing::master(&exp(), ports, (10_000, 10_000), Some(rows_tx)).unwrap();
    (work, sent, rows)
}

/// A 1 kHz master from the start: the command of step k (seq k + 1, sent
/// `late_ns` after its deadline) once the clock has reached its send time,
/// with `x_m_rad` of `x(k)`.
fn commands_at_1khz(
    clock: &Shared,
    late_ns: u64,
    x: impl Fn(u64) -> f64,
) -> impl FnMut() -> Option<CommandSample> {
    let c2 = clock.clone();
    let mut k = 0;
    move || {
        let t = T0 + late_ns + k * MS;
        if c2.now() < t {
            return None;
        }
        k += 1;
        Some(command(k, t, x(k - 1)))
    }
}

fn drain_rows<R: Copy>(c: &mut Consumer<StepRow<R>>) -> Vec<R> {
    drain_steps(c).into_iter().map(|s| s.row).collect()
}

fn drain_steps<R: Copy>(c: &mut Consumer<StepRow<R>>) -> Vec<StepRow<R>> {
    let mut v = Vec::new();
    c.drain(|r| v.push(*r));
    v
}

struct Ran<W> {
    end: LoopEnd,
    timing: LoopRecorder,
    ctl: ScriptedControl,
    work: W,
}

/// [`run_loop`] of `secs` with heartbeats every 100 ms and no stop.
fn run_for<W: Work>(role: protocol::Role, clock: &Shared, work: W, secs: f64) -> Ran<W> {
    let ctl = ScriptedControl::new(100 * MS);
    run_loop(role, &mut clock.clone(), work, start(secs), ctl)
}

fn run_loop<W: Work>(
    role: protocol::Role,
    clock: &mut Shared,
    mut work: W,
    st: Start,
    mut ctl: ScriptedControl,
) -> Ran<W> {
    let (end, timing) =
        testing::run_loop(role, &opts(), (clock, &mut ctl), &mut work, &st).unwrap();
    Ran {
        end,
        timing,
        ctl,
        work,
    }
}

#[test]
fn master_overrun_skips_deadlines_and_steps_with_the_longer_dt() {
    let clock = Shared::new(
        ManualClock::new(T0 - 10 * MS)
            .with_latency(20_000)
            .with_read_cost(500),
    );
    let (work, sent, mut rows) = master_work(|| None);
    // Wake #1200 (about 1.2 s in) lands 3.5 ms late.
    for _ in 0..1199 {
        clock.push_latency(20_000);
    }
    clock.push_latency(3 * MS + MS / 2);
    let ran = run_for(protocol::Role::Master, &clock, work, 2.0);
    let t = ran.timing.dump();
    assert_eq!(ran.end.stopped_by, StopReason::Duration);
    assert_eq!(t.missed_deadlines, 3);
    // Every grid point of the 2 s run is a cycle or a counted miss.
    assert_eq!(t.cycles + t.missed_deadlines, 2000);
    let rows = drain_rows(&mut rows);
    assert_eq!(rows.len() as u64, t.cycles);
    let gap = rows
        .windows(2)
        .find(|w| w[1].t_s - w[0].t_s > 1.5e-3)
        .unwrap();
    assert!(
        (gap[1].t_s - gap[0].t_s - 4e-3).abs() < 1e-9,
        "{:?}",
        (gap[0].t_s, gap[1].t_s)
    );
    // The late wake is its deadline's latency, as cyclictest counts it.
    assert!(t.wakeup_latency.percentiles_us.max >= 3499.0);
    // Sequence numbers are the step index + 1: the gap shows on the wire.
    let seqs: Vec<u64> = sent.take_all().iter().map(|c| c.seq).collect();
    assert_eq!(seqs.first(), Some(&1));
    assert_eq!(seqs.windows(2).filter(|w| w[1] - w[0] == 4).count(), 1);
    assert!(
        seqs.windows(2)
            .all(|w| w[1] - w[0] == 1 || w[1] - w[0] == 4)
    );
}

#[test]
fn master_watchdog_trips_without_feedback_and_clears_when_it_returns() {
    let clock = Shared::new(ManualClock::new(T0 - 10 * MS).with_latency(10_000));
    let c2 = clock.clone();
    let seq = Rc::new(Cell::new(0u64));
    let next = Rc::new(Cell::new(T0));
    let (s2, n2) = (seq.clone(), next.clone());
    // A 5 Hz peer, silent from 1.0 s to 2.5 s of the run.
    let feed = move || {
        let now = c2.now();
        if now < n2.get() {
            return None;
        }
        let t = n2.get();
        n2.set(t + 200 * MS);
        let run_s = (t - T0) as f64 * 1e-9;
        if (1.0..2.5).contains(&run_s) {
            return None;
        }
        s2.set(s2.get() + 1);
        Some(feedback(s2.get(), t.saturating_sub(MS), 20.0))
    };
    let (work, sent, mut rows) = master_work(feed);
    let ran = run_for(protocol::Role::Master, &clock, work, 4.0);
    let rows = drain_rows(&mut rows);
    let timeout = exp().runtime.feedback_timeout_s;
    let tripped: Vec<f64> = rows
        .iter()
        .filter(|r| r.watchdog == 1)
        .map(|r| r.t_s)
        .collect();
    let (first, last) = (tripped[0], *tripped.last().unwrap());
    // Last feedback at 0.8 s: trips once its age passes the timeout, clears
    // at the first sample after the silence (2.6 s).
    assert!((first - (0.8 + timeout)).abs() < 2e-3, "tripped at {first}");
    assert!((last - 2.6).abs() < 2e-3, "cleared after {last}");
    assert_eq!(ran.work.watchdog_trips, 1);
    // The heartbeats said so, and so did the samples' flags.
    let states: Vec<ProcState> = ran.ctl.beats.iter().map(|b| b.state).collect();
    assert!(states.contains(&ProcState::SafeState) && states.last() == Some(&ProcState::Running));
    let flagged = sent
        .take_all()
        .iter()
        .filter(|c| c.flags & protocol::sample_flags::SAFE_STATE != 0)
        .count();
    assert_eq!(flagged, tripped.len());
}

#[test]
fn rogue_samples_are_counted_and_never_reach_the_device() {
    let clock = Shared::new(ManualClock::new(T0 - 10 * MS).with_latency(10_000));
    let c2 = clock.clone();
    let mut script: Vec<(u64, FeedbackSample)> = vec![
        (T0 + 100 * MS, feedback(10, T0, 30.0)),
        (T0 + 300 * MS, feedback(11, T0, f64::NAN)),
        (T0 + 300 * MS, feedback(12, T0, 1e9)),
        (T0 + 300 * MS, feedback(9, T0, -80.0)),
        (T0 + 300 * MS, feedback(10, T0, -80.0)),
        (
            T0 + 300 * MS,
            FeedbackSample {
                pc_mode: 9,
                ..feedback(13, T0, -80.0)
            },
        ),
        (T0 + 500 * MS, feedback(20, T0, 40.0)),
    ];
    script.reverse();
    let feed = move || {
        let now = c2.now();
        if script.last().is_some_and(|(at, _)| now >= *at) {
            return script.pop().map(|(_, s)| s);
        }
        None
    };
    let (work, _sent, mut rows) = master_work(feed);
    let ran = run_for(protocol::Role::Master, &clock, work, 1.0);
    let rows = drain_rows(&mut rows);
    let units = teleop::UnitMap::from_experiment(&exp());
    // Only 30 lbf and then 40 lbf were ever used.
    for r in &rows {
        assert!(r.f_mc.is_finite());
        let lbf = r.f_mc / units.master_force_per_lbf;
        assert!(
            lbf == 0.0 || (lbf - 30.0).abs() < 1e-9 || (lbf - 40.0).abs() < 1e-9,
            "{lbf}"
        );
    }
    let d = ran.work.rx.dump();
    assert_eq!((d.received, d.accepted, d.rejected), (7, 2, 5));
    assert_eq!(
        (
            d.rejects.non_finite,
            d.rejects.out_of_range,
            d.rejects.seq_backwards,
            d.rejects.duplicate,
            d.rejects.bad_mode
        ),
        (1, 1, 1, 1, 1)
    );
    assert_eq!(ran.ctl.beats.last().unwrap().rejected, 5);
}

#[test]
fn a_late_joiner_starts_on_the_common_grid_and_continues_the_sequence() {
    // Started 734.5 ms into the run (a restarted master).
    let clock = Shared::new(ManualClock::new(T0 + 734 * MS + MS / 2).with_latency(10_000));
    let (work, sent, mut rows) = master_work(|| None);
    let ran = run_for(protocol::Role::Master, &clock, work, 1.0);
    // The first deadline at least 2 ms ahead: 737 ms.
    assert_eq!(ran.end.joined_index, 737);
    let rows = drain_rows(&mut rows);
    assert!((rows[0].t_s - 0.737).abs() < 1e-12);
    assert_eq!(rows.len(), 1000 - 737);
    assert_eq!(sent.peek_all()[0].seq, 738);
    assert_eq!(ran.timing.dump().missed_deadlines, 0);
}

#[test]
fn a_stop_command_ends_the_loop_at_the_next_heartbeat() {
    let clock = Shared::new(ManualClock::new(T0 - 10 * MS).with_latency(10_000));
    let (work, _sent, mut rows) = master_work(|| None);
    let mut ctl = ScriptedControl::new(100 * MS);
    ctl.stop_at_ns = Some(T0 + 1_250 * MS);
    let mut c = clock.clone();
    let ran = run_loop(protocol::Role::Master, &mut c, work, start(4.0), ctl);
    assert_eq!(ran.end.stopped_by, StopReason::Control);
    let last = drain_rows(&mut rows).last().unwrap().t_s;
    // Heartbeats every 100 ms: the stop is seen at the first one after 1.25 s.
    assert!((1.25..1.36).contains(&last), "{last}");
    // A signal stops it before the wake's work.
    let (work, _s, mut rows) = master_work(|| None);
    let mut ctl = ScriptedControl::new(100 * MS);
    ctl.interrupt_after_beats = Some(3);
    let clock = Shared::new(ManualClock::new(T0 - 10 * MS).with_latency(10_000));
    let mut c = clock.clone();
    let ran = run_loop(protocol::Role::Master, &mut c, work, start(4.0), ctl);
    assert_eq!(ran.end.stopped_by, StopReason::Signal);
    assert!(drain_rows(&mut rows).len() < 400);
}

#[test]
fn execution_time_is_wake_to_the_end_of_the_cycle_including_the_heartbeat() {
    // Every clock read costs 1 µs: a cycle reads the clock a fixed number
    // of times (send stamp, heartbeat check, end), plus the heartbeat's.
    let clock = Shared::new(
        ManualClock::new(T0 - 10 * MS)
            .with_latency(10_000)
            .with_read_cost(1_000),
    );
    let (work, _sent, _rows) = master_work(|| None);
    let ran = run_for(protocol::Role::Master, &clock, work, 1.0);
    let t = ran.timing.dump();
    let exec = &t.exec_time.percentiles_us;
    // Without a heartbeat: send stamp + heartbeat check + end = 3 reads
    // after the wake's own; with one, the beat's stamp is the check's read.
    assert!((exec.min - 3.0).abs() < 0.01, "{exec:?}");
    assert!(exec.max < 5.0, "{exec:?}");
    assert_eq!(ran.ctl.beats.len(), 10);
}

#[test]
fn the_slave_steps_every_thousand_polls_on_the_newest_command() {
    let clock = Shared::new(ManualClock::new(T0 - 10 * MS).with_latency(5_000));
    // A 1 kHz master publishing x_m = its seq as rad/1e4.
    let feed = commands_at_1khz(&clock, 0, |k| (k + 1) as f64 * 1e-4);
    let e = exp();
    let (tx, sent) = channel(64);
    let (rows_tx, mut rows) = ring::<StepRow<SlaveRow>>(64);
    let work = testing::slave(&e, (FnInbox(feed), tx), (10_000, 100), Some(rows_tx)).unwrap();
    let ran = run_for(protocol::Role::Slave, &clock, work, 2.0);
    let t = ran.timing.dump();
    // Steps only are cycles: 10 in 2 s at 5 Hz, each woken on its own tick.
    assert_eq!((t.cycles, t.missed_deadlines), (10, 0));
    assert!(
        (t.wakeup_latency.percentiles_us.max - 5.0).abs() < 0.01,
        "{:?}",
        t.wakeup_latency.percentiles_us
    );
    assert!((t.rate_hz - 5.0).abs() < 1e-6);
    let steps = drain_steps(&mut rows);
    // Each row carries its step's place on the timeline (what a replay needs).
    assert!(steps.iter().enumerate().all(|(i, s)| s.index == i as u64));
    assert!(
        steps
            .windows(2)
            .all(|w| w[1].wake_ns - w[0].wake_ns == 200 * MS)
    );
    let rows: Vec<SlaveRow> = steps.iter().map(|s| s.row).collect();
    assert_eq!(rows.len(), 10);
    // Each step used the newest command: the one sent at its own deadline
    // (received at the step's wake: polls every 200 µs, published at whole ms).
    let ratio = e.steering_ratio;
    for (i, r) in rows.iter().enumerate() {
        let k = (i as u64) * 200;
        assert!(
            (r.x_sc_without_pc_rad - (k + 1) as f64 * 1e-4 * ratio).abs() < 1e-12,
            "step {i}"
        );
    }
    assert_eq!(
        sent.take_all().iter().map(|f| f.seq).collect::<Vec<_>>(),
        (1..=10).collect::<Vec<_>>()
    );
    // Every command was received between the steps (2000 of them).
    assert_eq!(ran.work.rx.dump().accepted, 2000);
}

#[test]
fn the_shim_releases_each_sample_at_its_due_time_and_accounts_for_all() {
    let clock = Shared::new(ManualClock::new(T0 - 10 * MS).with_latency(30_000));
    let e = exp();
    let delay_ns = 100 * MS; // deterministic.toml: constant 0.1 s, no loss.
    let fwd_in = FnInbox(commands_at_1khz(&clock, 20_000, |_| 0.0));
    let (fwd_out, fwd_got) = channel::<CommandSample>(4096);
    let (_bwd_pub, bwd_in) = channel::<FeedbackSample>(16);
    let (bwd_out, _bwd_got) = channel::<FeedbackSample>(16);
    let work = testing::shim(&e, (fwd_in, fwd_out), (bwd_in, bwd_out), (10_000, 100)).unwrap();
    let mut ran = run_for(protocol::Role::Shim, &clock, work, 1.0);
    let got = fwd_got.take_all();
    // Received at the first poll after the send: within one poll period (and
    // the scripted 30 µs wake-up latency).
    let poll = loop_spec(protocol::Role::Shim, &e, &opts())
        .unwrap()
        .schedule
        .tick_ns;
    for s in &got {
        // Released on the due time exactly (the scripted spin is exact).
        assert_eq!(s.shim_tx_ns, s.t_send_ns + delay_ns, "seq {}", s.seq);
        assert_eq!(s.requested_delay_ns, delay_ns);
        let waited = s.shim_rx_ns - s.t_send_ns;
        assert!(
            s.shim_rx_ns >= s.t_send_ns && waited <= poll + 30_000,
            "{waited}"
        );
    }
    let (links, rec) = ran.work.finish();
    let fwd = &links[0];
    // Sent in the run: ~1000; released: those due before its end; the rest
    // still held, every one accounted for.
    assert_eq!(
        fwd.offered.len(),
        got.len() as u64 + fwd.in_flight_at_stop.len()
    );
    assert!((890..=901).contains(&got.len()), "{}", got.len());
    assert_eq!(rec.forward.delivered, got.len() as u64);
    // 0 ns late (the histogram's lowest bucket is 1 ns).
    assert!(rec.release_lateness.percentiles_us.max <= 0.001);
}

#[test]
fn feedback_echoes_the_newest_command_and_the_master_measures_the_round_trip() {
    // Slave: commands at 1 kHz; each feedback echoes the newest one and how
    // long the slave held it.
    let clock = Shared::new(ManualClock::new(T0 - 10 * MS).with_latency(5_000));
    let feed = commands_at_1khz(&clock, 0, |_| 0.0);
    let (tx, sent) = channel(64);
    let work = testing::slave(&exp(), (FnInbox(feed), tx), (10_000, 100), None).unwrap();
    run_for(protocol::Role::Slave, &clock, work, 1.0);
    for f in sent.take_all() {
        let (seq, t_send, hold) = f.echo().unwrap();
        assert_eq!(
            t_send,
            T0 + (seq - 1) * MS,
            "the command's own stamp, unchanged"
        );
        // Sent after that command arrived (its first poll after the send).
        assert!(f.t_send_ns >= t_send + hold && hold < 2 * MS, "{f:?}");
    }
    // Master: feedback echoing commands sent 100 ms before it arrives,
    // held 30 ms by the slave: the round trip is the transit, 70 ms + the
    // 10 µs wake-up latency.
    let clock = Shared::new(ManualClock::new(T0 - 10 * MS).with_latency(10_000));
    let c2 = clock.clone();
    let next = Rc::new(Cell::new(T0 + 200 * MS));
    let mut seq = 0;
    let (work, _sent, _rows) = master_work(move || {
        let now = c2.now();
        if now < next.get() {
            return None;
        }
        let t = next.get();
        next.set(t + 200 * MS);
        seq += 1;
        let mut f = feedback(seq, t, 10.0);
        f.stamp_echo(seq * 100, t - 100 * MS, 30 * MS);
        Some(f)
    });
    let ran = run_for(protocol::Role::Master, &clock, work, 1.0);
    let rt = ran.work.round_trip_dump().unwrap();
    assert_eq!(rt.count(), 4);
    let p = rt.percentiles_us;
    assert!(
        (p.min - 70_010.0).abs() < 70.0 && (p.max - 70_010.0).abs() < 70.0,
        "{p:?}"
    );
}
