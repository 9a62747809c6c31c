//! The one loop allocates nothing in its steady state, in every role: the
//! master's and the slave's `Side` work and the shim's two link directions,
//! on in-memory ports and a scripted clock, with rows streaming into their
//! ring, live counters and interval histograms attached, and heartbeats.
//! `rtalloc` is the global allocator, so both counts are exact: allocation
//! events on the loop thread, and allocations that reached the system
//! allocator.

#![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test

use protocol::{CommandSample, FeedbackSample, ProcState, Role};
use runtime::ProcessOpts;
use runtime::control::{Beat, Control};
use runtime::mem::{FnInbox, channel};
use runtime::process_loop::Work;
use runtime::steady::SteadyCounts;
use runtime::testing::{self, T0, command, feedback};
use telemetry::ring::ring;
use telemetry::tap::StepRow;
use teleop::{MasterRow, SlaveRow};

#[global_allocator]
static ALLOC: rtalloc::RtAlloc = rtalloc::RtAlloc::new();

/// Heartbeats every 100 ms, counted, never stored.
#[derive(Default)]
struct Beats {
    next: u64,
    n: u64,
    last: Option<ProcState>,
}

impl Control for Beats {
    fn beat_due(&self, now_ns: u64) -> bool {
        now_ns >= self.next
    }
    fn beat(&mut self, b: &Beat) -> bool {
        self.next = b.t_ns + 100_000_000;
        self.n += 1;
        self.last = Some(b.state);
        true
    }
    fn stop_commanded(&mut self) -> bool {
        false
    }
    fn interrupted(&self) -> bool {
        false
    }
}

fn exp() -> config::Experiment {
    testing::experiment().unwrap()
}

/// Runs `work` for `secs` on the scripted clock; the steady-state counts and cycles.
fn run<W: Work>(role: Role, mut work: W, secs: f64) -> (SteadyCounts, u64) {
    let opts = ProcessOpts {
        alloc: Some(&ALLOC),
        ..ProcessOpts::new(ptdpc::PcMode::Ptdpc, "unit", "/nonexistent")
    };
    let mut clock = rt::ManualClock::new(T0 - 10_000_000)
        .with_latency(20_000)
        .with_read_cost(300);
    let mut ctl = Beats::default();
    let start = testing::start(secs);
    let (end, timing) =
        testing::run_loop(role, &opts, (&mut clock, &mut ctl), &mut work, &start).unwrap();
    assert!(ctl.n > 0 && ctl.last.is_some());
    (end.steady, timing.cycles())
}

fn check(role: Role, (s, cycles): (SteadyCounts, u64), min_cycles: u64) {
    println!("{role}: {cycles} cycles, steady state {s:?}");
    assert!(s.cycles >= min_cycles, "{role}: {s:?}");
    assert_eq!(s.allocs, 0, "{role}: allocations on the loop thread");
    assert_eq!(s.ipc_allocs, 0, "{role}: in-memory ports allocate nothing");
    assert_eq!(s.system_allocs, Some(0), "{role}: system allocator reached");
}

fn master() {
    let e = exp();
    let mut seq = 0u64;
    let mut polls = 0u64;
    // A 5 Hz peer: a feedback sample on every 400th receive call (a drain
    // that finds nothing makes one call, one that finds a sample two).
    let feed = move || {
        polls += 1;
        polls.is_multiple_of(400).then(|| {
            seq += 1;
            feedback(seq, T0, 10.0)
        })
    };
    let (tx, _rx) = channel::<CommandSample>(64);
    let (rows, _drain) = ring::<StepRow<MasterRow>>(1024);
    let work = testing::master(&e, (FnInbox(feed), tx), (100_000, 100_000), Some(rows)).unwrap();
    // 3 s: the ring (1024 rows) fills and then drops, which must not allocate either.
    check(Role::Master, run(Role::Master, work, 3.0), 2_000);
}

fn slave() {
    let e = exp();
    let mut seq = 0u64;
    let mut fresh = false;
    // One command per poll: a drain takes it and then finds the queue empty.
    let feed = move || {
        fresh = !fresh;
        if !fresh {
            return None;
        }
        seq += 1;
        Some(command(seq, T0, 0.01))
    };
    let (tx, _rx) = channel::<FeedbackSample>(64);
    let (rows, _drain) = ring::<StepRow<SlaveRow>>(64);
    let work = testing::slave(&e, (FnInbox(feed), tx), (100_000, 1_000), Some(rows)).unwrap();
    check(Role::Slave, run(Role::Slave, work, 3.0), 10);
}

fn shim() {
    let e = exp();
    let mut seq = 0u64;
    let mut t = T0;
    let mut fresh = false;
    // One command per drain, each sent 1 ms after the previous.
    let fwd_in = FnInbox(move || {
        fresh = !fresh;
        if !fresh {
            return None;
        }
        seq += 1;
        t += 1_000_000;
        Some(command(seq, t - 100_000, 0.0))
    });
    let (fwd_out, _f) = channel::<CommandSample>(64);
    let (_bp, bwd_in) = channel::<FeedbackSample>(8);
    let (bwd_out, _b) = channel::<FeedbackSample>(8);
    let work = testing::shim(&e, (fwd_in, fwd_out), (bwd_in, bwd_out), (100_000, 1_000)).unwrap();
    check(Role::Shim, run(Role::Shim, work, 3.0), 1_000);
}

fn main() {
    master();
    println!("test master_loop_allocates_nothing ... ok");
    slave();
    println!("test slave_loop_allocates_nothing ... ok");
    shim();
    println!("test shim_loop_allocates_nothing ... ok");
}
