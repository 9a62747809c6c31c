//! The time source of a real-time loop, as a trait, so one loop body runs on
//! CLOCK_MONOTONIC in the processes and on a scripted clock in unit tests
//! (overruns, late joins and watchdog timeouts without waiting for them).

const NS_PER_S: u64 = 1_000_000_000;

/// A monotonic nanosecond clock a loop can sleep on.
pub trait Clock {
    /// Now, in ns on this clock.
    fn now_ns(&mut self) -> u64;
    /// Sleeps until `t_ns` (absolute); returns at once if it has passed.
    /// Returns false if the sleep failed (the caller counts it; it wakes early).
    fn sleep_until_ns(&mut self, t_ns: u64) -> bool;
    /// Sleeps until `spin_ns` before `t_ns`, then busy-waits to `t_ns`, so the
    /// caller leaves on time rather than one wake-up latency late.
    fn sleep_spin_until_ns(&mut self, t_ns: u64, spin_ns: u64) -> bool {
        let ok = self.sleep_until_ns(t_ns.saturating_sub(spin_ns));
        while self.now_ns() < t_ns {
            std::hint::spin_loop();
        }
        ok
    }
}

/// CLOCK_MONOTONIC with `clock_nanosleep(TIMER_ABSTIME)`.
#[derive(Debug, Clone, Copy, Default)]
pub struct Monotonic;

impl Clock for Monotonic {
    #[inline]
    fn now_ns(&mut self) -> u64 {
        now_ns()
    }

    #[inline]
    fn sleep_until_ns(&mut self, t_ns: u64) -> bool {
        sleep_until_ns(t_ns).is_ok()
    }
}

/// CLOCK_MONOTONIC now, in ns.
pub fn now_ns() -> u64 {
    clock_ns(libc::CLOCK_MONOTONIC)
}

/// The CPU time the calling thread has used, in ns (CLOCK_THREAD_CPUTIME_ID:
/// what a budget of a thread's own work is measured in, blind to the time
/// it spent preempted).
pub fn thread_cpu_ns() -> u64 {
    clock_ns(libc::CLOCK_THREAD_CPUTIME_ID)
}

fn clock_ns(id: libc::clockid_t) -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec; both clock ids always exist on Linux.
    let rc = unsafe { libc::clock_gettime(id, &mut ts) };
    if rc != 0 {
        // Cannot happen with a valid clock id and pointer; 0 keeps callers panic-free.
        return 0;
    }
    (ts.tv_sec as u64)
        .saturating_mul(NS_PER_S)
        .saturating_add(ts.tv_nsec as u64)
}

/// Sleep until the absolute CLOCK_MONOTONIC time `t_ns`, retrying on EINTR (a signal must not
/// shorten a period). Returns at once if `t_ns` has passed.
pub fn sleep_until_ns(t_ns: u64) -> Result<(), crate::RtError> {
    let ts = libc::timespec {
        tv_sec: (t_ns / NS_PER_S) as libc::time_t,
        tv_nsec: (t_ns % NS_PER_S) as libc::c_long,
    };
    loop {
        // SAFETY: `ts` is a valid timespec; with TIMER_ABSTIME the remainder pointer is unused
        // and may be null.
        let rc = unsafe {
            libc::clock_nanosleep(
                libc::CLOCK_MONOTONIC,
                libc::TIMER_ABSTIME,
                &ts,
                std::ptr::null_mut(),
            )
        };
        match rc {
            0 => return Ok(()),
            libc::EINTR => continue,
            errno => return Err(crate::RtError::Clock { errno }),
        }
    }
}

/// A scripted clock for tests: time moves only when the code under test
/// sleeps (to the target plus the next scripted wake-up latency) or reads
/// the clock (by `read_cost_ns` per read, to model execution time).
#[derive(Debug, Clone)]
pub struct ManualClock {
    now: u64,
    /// Added to each sleep's target, in order; then `default_latency_ns`.
    latencies: std::collections::VecDeque<u64>,
    default_latency_ns: u64,
    read_cost_ns: u64,
    sleeps: u64,
}

impl ManualClock {
    pub fn new(start_ns: u64) -> Self {
        Self {
            now: start_ns,
            latencies: std::collections::VecDeque::new(),
            default_latency_ns: 0,
            read_cost_ns: 0,
            sleeps: 0,
        }
    }

    /// Every wake-up lands this late unless scripted otherwise.
    pub fn with_latency(mut self, ns: u64) -> Self {
        self.default_latency_ns = ns;
        self
    }

    /// Each `now_ns` read advances time by this much.
    pub fn with_read_cost(mut self, ns: u64) -> Self {
        self.read_cost_ns = ns;
        self
    }

    /// The next wake-up lands `ns` late (queued after earlier scripted ones).
    pub fn push_latency(&mut self, ns: u64) {
        self.latencies.push_back(ns);
    }

    /// Jumps forward (e.g. a process frozen for a while).
    pub fn advance(&mut self, ns: u64) {
        self.now = self.now.saturating_add(ns);
    }

    /// Time without advancing it.
    pub fn peek_ns(&self) -> u64 {
        self.now
    }

    /// Sleeps taken so far.
    pub fn sleeps(&self) -> u64 {
        self.sleeps
    }
}

impl Clock for ManualClock {
    fn now_ns(&mut self) -> u64 {
        let t = self.now;
        self.now = self.now.saturating_add(self.read_cost_ns);
        t
    }

    fn sleep_until_ns(&mut self, t_ns: u64) -> bool {
        self.sleeps += 1;
        let late = self
            .latencies
            .pop_front()
            .unwrap_or(self.default_latency_ns);
        if t_ns > self.now {
            self.now = t_ns.saturating_add(late);
        } else {
            self.now = self.now.saturating_add(late);
        }
        true
    }

    fn sleep_spin_until_ns(&mut self, t_ns: u64, _spin_ns: u64) -> bool {
        // A spin leaves on time unless a latency is scripted (a preemption).
        self.sleeps += 1;
        let late = self.latencies.pop_front().unwrap_or(0);
        self.now = self.now.max(t_ns).saturating_add(late);
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn now_is_monotonic_and_nonzero() {
        let a = now_ns();
        let b = now_ns();
        assert!(a > 0);
        assert!(b >= a);
    }

    #[test]
    fn sleep_until_past_returns_ok() {
        assert!(sleep_until_ns(0).is_ok());
        let t = now_ns() + 100_000;
        sleep_until_ns(t).unwrap();
        assert!(now_ns() >= t);
    }

    #[test]
    fn manual_clock_moves_on_sleep_and_reads() {
        let mut c = ManualClock::new(1_000).with_latency(10).with_read_cost(1);
        c.push_latency(500);
        assert!(c.sleep_until_ns(2_000));
        assert_eq!(c.now_ns(), 2_500);
        assert_eq!(c.now_ns(), 2_501);
        c.sleep_until_ns(3_000);
        assert_eq!(c.peek_ns(), 3_010);
        // A target in the past still costs the latency.
        c.sleep_until_ns(0);
        assert_eq!(c.peek_ns(), 3_020);
        c.sleep_spin_until_ns(5_000, 100);
        assert_eq!(c.peek_ns(), 5_000);
        assert_eq!(c.sleeps(), 4);
    }

    #[test]
    fn monotonic_sleeps_to_the_target() {
        let mut c = Monotonic;
        let t = c.now_ns() + 200_000;
        assert!(c.sleep_spin_until_ns(t, 100_000));
        assert!(c.now_ns() >= t);
    }
}
