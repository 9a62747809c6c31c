//! The one process loop. Every role (master, slave, shim) runs this body;
//! what it steps is a [`Work`]. Each wake:
//!
//! 1. wait for the next grid tick of the [`Schedule`] (absolute time,
//!    `rt::PeriodicTimer`, the configured overrun policy), or for the
//!    work's next event between ticks if that comes first (the shim's
//!    releases: approached by sleeping, then spinning `spin_ns`);
//! 2. stop if the run is over or a signal arrived;
//! 3. on a *cycle* (a tick on which the device steps: every tick of the
//!    master and the shim, every `step_every`-th of the slave; and every
//!    early event), open the steady-state window after warm-up and record
//!    the wake-up latency against the cycle's deadline and the deadlines
//!    missed since the previous cycle;
//! 4. run the work: it drains and validates every input (one receive path,
//!    `lanes::RxLane`), steps its device on a cycle, and publishes (one send
//!    path, `lanes::TxLane`);
//! 5. heartbeat if due, and poll the control service for a stop;
//! 6. on a cycle, record the **execution time**: from the wake to the end of
//!    steps 4–5 (drain, step, publish, heartbeat, control poll), the same
//!    definition in every role;
//! 7. store the live counters.
//!
//! Clock and control come in as traits, so this body runs unchanged on
//! CLOCK_MONOTONIC and iceoryx2 in the processes and on a scripted clock in
//! the unit tests. It allocates nothing and takes no lock.

use protocol::{Counters, ProcState};
use results::result::StopReason;
use rt::{Clock, OverrunPolicy, PeriodicTimer, Wake};
use telemetry::Hist;
use telemetry::live::LiveSide;
use telemetry::loop_timing::LoopRecorder;

use crate::control::{Beat, Control, Start};
use crate::steady::{Steady, SteadyCounts};

/// When a process wakes and when its device steps.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Schedule {
    /// The timer grid: a wake every `tick_ns` (the poll period).
    pub tick_ns: u64,
    /// Offset of the grid from the run's start.
    pub phase_ns: u64,
    /// The device steps every this many ticks.
    pub step_every: u64,
}

impl Schedule {
    pub fn step_ns(&self) -> u64 {
        self.tick_ns.saturating_mul(self.step_every.max(1))
    }
}

/// Everything about a loop but its work.
#[derive(Debug, Clone, Copy)]
pub struct LoopSpec {
    pub schedule: Schedule,
    pub overrun: OverrunPolicy,
    /// Cycles before the steady-state window opens.
    pub warmup_cycles: u64,
    /// Before an early event the loop sleeps until this long before it, then spins.
    pub spin_ns: u64,
    /// The global allocator is `rtalloc` (system allocations are counted).
    pub counts_system_allocs: bool,
}

/// A cycle: the device steps.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepTick {
    /// Step index on the run's timeline (the sample's `seq` is this + 1).
    pub index: u64,
    /// The absolute deadline of this step.
    pub deadline_ns: u64,
    /// Run time of the step (`index` × step period), as the simulator counts it.
    pub t_s: f64,
    /// Time since the previous step (longer after missed deadlines).
    pub dt_s: f64,
    /// Steps missed since the previous one.
    pub missed: u64,
}

/// What the work gets on each wake.
#[derive(Debug)]
pub struct Ctx<'a, C> {
    pub clock: &'a mut C,
    pub woke_ns: u64,
    pub start_at_ns: u64,
    /// Some on a cycle.
    pub step: Option<StepTick>,
}

/// What a role does inside the loop.
pub trait Work {
    /// While the process waits for the start (about every millisecond, not
    /// real-time): a device answers lifecycle requests here.
    fn before_start(&mut self, now_ns: u64) {
        let _ = now_ns;
    }
    /// Before the first wake: samples already queued (a restarted process
    /// joining a run in progress) waited for the process, not for IPC; take
    /// them without measuring their latency.
    fn on_start(&mut self, start: &Start, now_ns: u64);
    fn on_wake<C: Clock>(&mut self, ctx: &mut Ctx<'_, C>);
    /// The absolute time of the next event between ticks, if any.
    fn next_event_ns(&self, start_at_ns: u64) -> Option<u64> {
        let _ = start_at_ns;
        None
    }
    /// For the heartbeat: running or in its safe state.
    fn state(&self) -> ProcState;
    /// Samples rejected by validation so far, all inputs.
    fn rejected(&self) -> u64;
    /// The work's live counters now, per hop and link direction it has
    /// (the loop fills in its own three). Allocates nothing.
    fn counters(&self) -> Counters;
    /// Every histogram the work records into (for the live intervals).
    fn hists_mut(&mut self) -> Vec<&mut Hist>;
    /// Attaches every port to its peers (just before the first wake).
    fn connect(&mut self);
}

/// How the loop ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoopEnd {
    pub stopped_by: StopReason,
    /// First step index of this process (0 unless it joined late).
    pub joined_index: u64,
    pub last_step: Option<u64>,
    pub steady: SteadyCounts,
    /// Sleeps that failed (the loop woke early; should stay 0).
    pub sleep_errors: u64,
}

/// First step index whose deadline is at least 2 ms after `now_ns`: 0 for a
/// process that is ready before the start, later for one joining a run in
/// progress (after a restart).
pub fn join_index(origin_ns: u64, step_ns: u64, now_ns: u64) -> u64 {
    let earliest = now_ns.saturating_add(2_000_000);
    if earliest <= origin_ns {
        0
    } else {
        (earliest - origin_ns).div_ceil(step_ns.max(1))
    }
}

/// Runs `work` on `start`'s timeline until the run is over, a signal, or a
/// stop command.
#[allow(clippy::too_many_arguments)]
pub fn run<C: Clock, K: Control, W: Work>(
    spec: &LoopSpec,
    start: &Start,
    clock: &mut C,
    ctl: &mut K,
    work: &mut W,
    timing: &mut LoopRecorder,
    live: Option<&LiveSide>,
) -> LoopEnd {
    let sch = spec.schedule;
    let every = sch.step_every.max(1);
    let step_ns = sch.step_ns().max(1);
    let step_s = step_ns as f64 * 1e-9;
    let origin = start.start_at_ns.saturating_add(sch.phase_ns);
    let end = start.start_at_ns.saturating_add(start.duration_ns);
    let s0 = join_index(origin, step_ns, clock.now_ns());
    let j0 = s0.saturating_mul(every);
    let mut timer = PeriodicTimer::start_at(
        origin.saturating_add(s0.saturating_mul(step_ns)),
        sch.tick_ns,
        spec.overrun,
    );
    let mut steady = Steady::new(spec.warmup_cycles, spec.counts_system_allocs);
    let mut last_step: Option<u64> = None;
    let mut stopped_by = StopReason::Duration;
    work.connect();
    let now = clock.now_ns();
    work.on_start(start, now);

    loop {
        let wake = timer.wait_or_early(clock, work.next_event_ns(start.start_at_ns), spec.spin_ns);
        let (woke_ns, step) = match wake {
            Wake::Tick(t) => {
                let j = j0.saturating_add(t.grid_index);
                if j.saturating_mul(sch.tick_ns) >= start.duration_ns {
                    break;
                }
                let s = j / every;
                let step = last_step.is_none_or(|l| s > l).then(|| {
                    let (dt_s, missed) = match last_step {
                        Some(l) => ((s - l) as f64 * step_s, s - l - 1),
                        None => (step_s, s - s0),
                    };
                    StepTick {
                        index: s,
                        deadline_ns: origin.saturating_add(s.saturating_mul(step_ns)),
                        t_s: s as f64 * step_s,
                        dt_s,
                        missed,
                    }
                });
                if step.is_some() {
                    last_step = Some(s);
                }
                (t.woke_ns, step)
            }
            Wake::Early { target_ns, woke_ns } => {
                if target_ns >= end {
                    break;
                }
                // An event between ticks is a cycle of its own, on time at
                // its target.
                let step = StepTick {
                    index: last_step.unwrap_or(s0),
                    deadline_ns: target_ns,
                    t_s: target_ns.saturating_sub(start.start_at_ns) as f64 * 1e-9,
                    dt_s: 0.0,
                    missed: 0,
                };
                (woke_ns, Some(step))
            }
        };
        if ctl.interrupted() {
            stopped_by = StopReason::Signal;
            break;
        }
        if let Some(st) = &step {
            steady.on_cycle(timing.cycles());
            timing.on_wake(st.deadline_ns, woke_ns, st.missed);
        }
        if let Some(l) = live {
            l.tick();
        }
        work.on_wake(&mut Ctx {
            clock,
            woke_ns,
            start_at_ns: start.start_at_ns,
            step,
        });
        let now = clock.now_ns();
        if ctl.beat_due(now) {
            let beat = Beat {
                t_ns: now,
                state: work.state(),
                cycles: timing.cycles(),
                missed: timing.missed(),
                rejected: work.rejected(),
            };
            ctl.beat(&beat);
            if ctl.stop_commanded() {
                stopped_by = StopReason::Control;
            }
        }
        if step.is_some() {
            timing.on_done(woke_ns, clock.now_ns());
        }
        if let Some(l) = live {
            l.counters.store(&Counters {
                cycles: timing.cycles(),
                missed_deadlines: timing.missed(),
                rejected: work.rejected(),
                ..work.counters()
            });
        }
        if stopped_by == StopReason::Control {
            break;
        }
    }
    LoopEnd {
        stopped_by,
        joined_index: s0,
        last_step,
        steady: steady.finish(),
        sleep_errors: timer.sleep_errors(),
    }
}

#[cfg(test)]
mod tests;
