//! Absolute-time periodic timer.
//!
//! Why absolute time: each deadline is computed as `t0 + k·period` and slept to with
//! `clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME)`. A relative `sleep(period)` adds the loop
//! body's run time and the wake-up latency to every cycle, so the loop drifts and its rate is
//! wrong; on the absolute grid errors never accumulate, and the wake-up latency (woke − deadline,
//! as rt-tests' cyclictest defines it) is a clean per-cycle measurement.
//!
//! Why [`OverrunPolicy::Skip`] is the default: when a cycle overruns, the deadlines it covered
//! are gone. Running them back to back (catch-up) would step a 1 kHz haptic loop several times
//! within microseconds on stale inputs, a burst of torque commands the operator feels and the
//! passivity observer sees as a power spike. Skipping keeps the loop on its phase, and every
//! skipped deadline is counted (per tick and in total) so the caller can scale its `dt` and the
//! report can show the overruns, instead of hiding them as lateness.
//!
//! `wait()` allocates nothing and makes no syscall but `clock_gettime` (vDSO) and
//! `clock_nanosleep`.

use crate::clock::{Clock, Monotonic, now_ns};

/// What to do when one or more deadlines have already passed when [`PeriodicTimer::wait`] is
/// called (the loop body overran, or the thread was preempted).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub enum OverrunPolicy {
    /// Count every deadline that already passed as missed and sleep to the next future deadline
    /// on the same grid (`t0 + k·period`).
    #[default]
    Skip,
    /// Return at once for each passed deadline, one per `wait()`, reporting each as late but
    /// none as missed.
    CatchUp,
}

/// One period of a [`PeriodicTimer`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Tick {
    /// The absolute CLOCK_MONOTONIC deadline this tick was scheduled for.
    pub deadline_ns: u64,
    /// CLOCK_MONOTONIC time read right after waking.
    pub woke_ns: u64,
    /// `woke_ns − deadline_ns` (0 if the clock read somehow precedes the deadline).
    pub wakeup_latency_ns: u64,
    /// Number of ticks returned before this one (0 for the first tick).
    pub cycle: u64,
    /// Grid index `k` of this deadline: `deadline_ns = t0 + k·period`. Equals `cycle` until a
    /// deadline is skipped.
    pub grid_index: u64,
    /// Deadlines skipped just before this tick (always 0 under [`OverrunPolicy::CatchUp`]).
    pub missed: u64,
}

/// A periodic loop on an absolute CLOCK_MONOTONIC grid.
#[derive(Debug, Clone)]
pub struct PeriodicTimer {
    period_ns: u64,
    t0_ns: u64,
    policy: OverrunPolicy,
    next_index: u64,
    cycle: u64,
    missed_total: u64,
    sleep_errors: u64,
}

impl PeriodicTimer {
    /// A timer whose first deadline is one period from now. A zero period is raised to 1 ns so
    /// the grid stays well defined.
    pub fn new(period_ns: u64, policy: OverrunPolicy) -> Self {
        let period_ns = period_ns.max(1);
        Self::start_at(now_ns().saturating_add(period_ns), period_ns, policy)
    }

    /// A timer whose first deadline is `t0_ns` (CLOCK_MONOTONIC); e.g. to put several
    /// processes on one shared grid.
    pub fn start_at(t0_ns: u64, period_ns: u64, policy: OverrunPolicy) -> Self {
        Self {
            period_ns: period_ns.max(1),
            t0_ns,
            policy,
            next_index: 0,
            cycle: 0,
            missed_total: 0,
            sleep_errors: 0,
        }
    }

    /// The grid period.
    pub fn period_ns(&self) -> u64 {
        self.period_ns
    }

    /// The grid origin (deadline of index 0).
    pub fn t0_ns(&self) -> u64 {
        self.t0_ns
    }

    /// The overrun policy in force.
    pub fn policy(&self) -> OverrunPolicy {
        self.policy
    }

    /// The deadline the next `wait()` will aim for, before any skipping.
    pub fn next_deadline_ns(&self) -> u64 {
        self.deadline_of(self.next_index)
    }

    /// Ticks returned so far.
    pub fn cycles(&self) -> u64 {
        self.cycle
    }

    /// Deadlines skipped since the start.
    pub fn missed_total(&self) -> u64 {
        self.missed_total
    }

    /// `clock_nanosleep` failures other than EINTR (should stay 0; such a tick returns early
    /// rather than stall the loop).
    pub fn sleep_errors(&self) -> u64 {
        self.sleep_errors
    }

    fn deadline_of(&self, index: u64) -> u64 {
        self.t0_ns
            .saturating_add(index.saturating_mul(self.period_ns))
    }

    /// Sleep until the next deadline (CLOCK_MONOTONIC) and describe the wake-up.
    pub fn wait(&mut self) -> Tick {
        self.wait_on(&mut Monotonic)
    }

    /// [`wait`](Self::wait) on any [`Clock`].
    pub fn wait_on<C: Clock>(&mut self, clock: &mut C) -> Tick {
        loop {
            // Without an early target every wake is a tick.
            if let Wake::Tick(t) = self.wait_or_early(clock, None, 0) {
                return t;
            }
        }
    }

    /// Sleeps until the next grid deadline or, if it comes first, until
    /// `early_ns` (an event between grid points, e.g. a delayed sample's due
    /// time), which is approached by sleeping to `spin_ns` before it and
    /// spinning the rest. A wake at or after the grid deadline is a
    /// [`Wake::Tick`] (the overrun policy applies); an earlier one is a
    /// [`Wake::Early`] and leaves the grid untouched.
    pub fn wait_or_early<C: Clock>(
        &mut self,
        clock: &mut C,
        early_ns: Option<u64>,
        spin_ns: u64,
    ) -> Wake {
        let now = clock.now_ns();
        // The grid point this wait aims for: under Skip every one at or
        // before `now` is gone, so the first after it.
        let mut missed = 0;
        let mut deadline_ns = self.deadline_of(self.next_index);
        if self.policy == OverrunPolicy::Skip && now >= deadline_ns {
            missed = (now - deadline_ns) / self.period_ns + 1;
            deadline_ns = self.deadline_of(self.next_index.saturating_add(missed));
        }
        if let Some(e) = early_ns.filter(|e| *e < deadline_ns) {
            if now < e && !clock.sleep_spin_until_ns(e, spin_ns) {
                self.sleep_errors += 1;
            }
            let woke_ns = clock.now_ns();
            if woke_ns < deadline_ns {
                // The grid is untouched: the next wait plans it again.
                return Wake::Early {
                    target_ns: e,
                    woke_ns,
                };
            }
            // The early event ran into the grid deadline: this is that tick.
            return Wake::Tick(self.commit(deadline_ns, missed, woke_ns));
        }
        // Under CatchUp a passed deadline needs no syscall: return at once.
        if now < deadline_ns && !clock.sleep_until_ns(deadline_ns) {
            self.sleep_errors += 1;
        }
        let woke_ns = clock.now_ns();
        Wake::Tick(self.commit(deadline_ns, missed, woke_ns))
    }

    /// The tick for the planned `deadline_ns` (after `missed` skipped grid
    /// points), woken at `woke_ns`. Latency is measured against the deadline
    /// slept for, as cyclictest does, however late the wake.
    fn commit(&mut self, deadline_ns: u64, missed: u64, woke_ns: u64) -> Tick {
        self.next_index = self.next_index.saturating_add(missed);
        let tick = Tick {
            deadline_ns,
            woke_ns,
            wakeup_latency_ns: woke_ns.saturating_sub(deadline_ns),
            cycle: self.cycle,
            grid_index: self.next_index,
            missed,
        };
        self.missed_total += missed;
        self.cycle += 1;
        self.next_index = self.next_index.saturating_add(1);
        tick
    }
}

/// What woke a [`PeriodicTimer::wait_or_early`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Wake {
    /// A grid deadline.
    Tick(Tick),
    /// The early target, before the next grid deadline.
    Early { target_ns: u64, woke_ns: u64 },
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    #[test]
    fn two_hundred_ticks_on_grid() {
        let mut timer = PeriodicTimer::new(MS, OverrunPolicy::Skip);
        let t0 = timer.t0_ns();
        let mut skipped = 0;
        for expected_cycle in 0..200u64 {
            let tick = timer.wait();
            assert_eq!(tick.cycle, expected_cycle);
            skipped += tick.missed;
            // A noisy machine may make us miss some; the grid holds regardless.
            assert_eq!(tick.grid_index, expected_cycle + skipped);
            assert_eq!(tick.deadline_ns, t0 + tick.grid_index * MS);
            assert!(tick.woke_ns >= tick.deadline_ns, "woke before deadline");
            assert_eq!(tick.wakeup_latency_ns, tick.woke_ns - tick.deadline_ns);
        }
        assert_eq!(timer.cycles(), 200);
        assert_eq!(timer.missed_total(), skipped);
        assert_eq!(timer.sleep_errors(), 0);
    }

    #[test]
    fn start_at_sets_the_grid_origin() {
        let t0 = now_ns() + 2 * MS;
        let mut timer = PeriodicTimer::start_at(t0, MS, OverrunPolicy::CatchUp);
        assert_eq!(timer.next_deadline_ns(), t0);
        let tick = timer.wait();
        assert_eq!(tick.deadline_ns, t0);
        assert!(tick.woke_ns >= t0);
        assert_eq!(timer.next_deadline_ns(), t0 + MS);
    }

    #[test]
    fn skip_counts_overrun_and_reanchors_on_grid() {
        // On the scripted clock the overrun is exactly what the test says:
        // no scheduler noise can add or hide a deadline.
        use crate::clock::ManualClock;
        let period = 10 * MS;
        let mut c = ManualClock::new(0);
        let mut timer = PeriodicTimer::start_at(period, period, OverrunPolicy::Skip);
        let t0 = timer.t0_ns();
        let first = timer.wait_on(&mut c);
        assert_eq!(
            (first.deadline_ns, first.missed, first.woke_ns),
            (t0, 0, t0)
        );
        // Overrun: the body runs 3.5 periods past this tick's deadline,
        // covering the next 3 deadlines.
        c.advance(period * 7 / 2);
        let sleeps = c.sleeps();
        let tick = timer.wait_on(&mut c);
        assert_eq!(tick.missed, 3);
        assert_eq!(tick.deadline_ns, first.deadline_ns + 4 * period);
        assert_eq!(tick.grid_index, first.grid_index + 4);
        assert_eq!(tick.cycle, 1);
        // It slept to the re-anchored deadline, once, and woke on it.
        assert_eq!(c.sleeps(), sleeps + 1);
        assert_eq!(
            (tick.woke_ns, tick.wakeup_latency_ns),
            (tick.deadline_ns, 0)
        );
        assert_eq!(timer.missed_total(), 3);
        // A body that ends exactly on a deadline has missed that deadline too.
        c.advance(2 * period);
        let on_edge = timer.wait_on(&mut c);
        assert_eq!(on_edge.missed, 2);
        assert_eq!(on_edge.deadline_ns, tick.deadline_ns + 3 * period);
        assert_eq!(timer.missed_total(), 5);
        // The next deadline is in the future and still on the grid.
        let next = timer.next_deadline_ns();
        assert!(next > c.peek_ns());
        assert_eq!((next - t0) % period, 0);
    }

    #[test]
    fn catch_up_returns_each_missed_deadline_late() {
        use crate::clock::ManualClock;
        let period = 10 * MS;
        let mut c = ManualClock::new(0);
        let mut timer = PeriodicTimer::start_at(period, period, OverrunPolicy::CatchUp);
        let first = timer.wait_on(&mut c);
        c.advance(period * 7 / 2);
        let overrun_end = c.peek_ns();
        let sleeps = c.sleeps();
        // The three deadlines covered by the overrun come back one per wait,
        // in order, at once (no sleep), each as late as the overrun made it
        // and none counted as missed.
        for k in 1..=3u64 {
            let tick = timer.wait_on(&mut c);
            assert_eq!(tick.deadline_ns, first.deadline_ns + k * period);
            assert_eq!(tick.missed, 0);
            assert_eq!(tick.woke_ns, overrun_end);
            assert_eq!(tick.wakeup_latency_ns, overrun_end - tick.deadline_ns);
        }
        assert_eq!(c.sleeps(), sleeps, "a passed deadline needs no sleep");
        assert_eq!(timer.missed_total(), 0);
        // Caught up: the fourth is back on the grid, slept to and on time.
        let tick = timer.wait_on(&mut c);
        assert_eq!(tick.deadline_ns, first.deadline_ns + 4 * period);
        assert_eq!(
            (tick.woke_ns, tick.wakeup_latency_ns),
            (tick.deadline_ns, 0)
        );
        assert_eq!(c.sleeps(), sleeps + 1);
    }

    #[test]
    fn manual_clock_skip_counts_and_late_wake_keeps_its_deadline() {
        use crate::clock::ManualClock;
        let mut c = ManualClock::new(0);
        let mut t = PeriodicTimer::start_at(MS, MS, OverrunPolicy::Skip);
        let a = t.wait_on(&mut c);
        assert_eq!((a.deadline_ns, a.missed, a.wakeup_latency_ns), (MS, 0, 0));
        // A wake 1.2 periods late is that deadline's latency, not a skip.
        c.push_latency(MS + MS / 5);
        let b = t.wait_on(&mut c);
        assert_eq!((b.deadline_ns, b.missed), (2 * MS, 0));
        assert_eq!(b.wakeup_latency_ns, MS + MS / 5);
        // The next wait finds 3 ms passed: it skips it and aims for 4 ms.
        let d = t.wait_on(&mut c);
        assert_eq!((d.deadline_ns, d.missed, d.grid_index), (4 * MS, 1, 3));
        assert_eq!(t.missed_total(), 1);
    }

    #[test]
    fn early_target_wakes_between_grid_points() {
        use crate::clock::ManualClock;
        let mut c = ManualClock::new(0);
        let mut t = PeriodicTimer::start_at(MS, MS, OverrunPolicy::Skip);
        assert!(
            matches!(t.wait_or_early(&mut c, Some(MS / 2), 1000), Wake::Early { target_ns, woke_ns } if target_ns == MS / 2 && woke_ns == MS / 2)
        );
        // A target after the deadline is ignored: the tick comes first.
        match t.wait_or_early(&mut c, Some(3 * MS), 1000) {
            Wake::Tick(k) => assert_eq!((k.deadline_ns, k.grid_index), (MS, 0)),
            w => panic!("{w:?}"),
        }
        // An early wake preempted past the deadline is that tick.
        c.push_latency(MS);
        match t.wait_or_early(&mut c, Some(2 * MS - 10), 1000) {
            Wake::Tick(k) => {
                assert_eq!((k.deadline_ns, k.grid_index, k.missed), (2 * MS, 1, 0));
                assert_eq!(k.wakeup_latency_ns, MS - 10);
            }
            w => panic!("{w:?}"),
        }
    }

    #[test]
    fn zero_period_is_clamped() {
        let timer = PeriodicTimer::new(0, OverrunPolicy::Skip);
        assert_eq!(timer.period_ns(), 1);
    }
}
