//! Live statistics shared between a real-time loop and its writer thread:
//! counters the loop stores once per cycle, and double-buffered interval
//! histograms, so the writer can publish each interval while the loop runs.
//!
//! The real-time thread neither locks nor allocates for this:
//! - counters are `AtomicU64`s it stores with `Relaxed`;
//! - each histogram has two halves; the loop records into the half named by
//!   `active` and acknowledges it in `ack` (one load and one store per
//!   record, and once per cycle in [`LiveSide::tick`]). The writer flips
//!   `active` with a CAS and waits until `ack` shows the new half: from then
//!   on the loop never touches the old half (same-thread loads of `active`
//!   cannot go back), so the writer reads it, merges it and resets it before
//!   flipping back to it one interval later.
//! - at the end the loop closes the halves (`CLOSED`), after which neither
//!   half is touched by it and the writer takes the last interval.

use std::cell::UnsafeCell;
use std::marker::PhantomData;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};

use protocol::{CounterName, Counters};
use rt::LatencyHistogram;

use crate::TelemetryError;
use crate::hist::new_hist;

const CLOSED: usize = 2;

/// A whole-run histogram, optionally mirrored into a live interval
/// histogram (below). Recording never allocates.
#[derive(Debug)]
pub struct Hist {
    cum: LatencyHistogram,
    live: Option<LiveSlot>,
}

impl Hist {
    pub fn new(name: &str, max_ns: u64) -> Result<Self, TelemetryError> {
        Ok(Self {
            cum: new_hist(name, max_ns)?,
            live: None,
        })
    }

    #[inline]
    pub fn record(&mut self, value_ns: u64) {
        self.cum.record(value_ns);
        if let Some(l) = &self.live {
            l.record(value_ns);
        }
    }

    /// Everything recorded in the run.
    pub fn cum(&self) -> &LatencyHistogram {
        &self.cum
    }

    pub fn attach(&mut self, slot: LiveSlot) {
        self.live = Some(slot);
    }
}

pub(crate) struct Halves {
    halves: [Vec<UnsafeCell<LatencyHistogram>>; 2],
    /// The half the loop records into (0 or 1), or `CLOSED`.
    active: AtomicUsize,
    /// The half the loop last recorded into, or `CLOSED`.
    ack: AtomicUsize,
}

// SAFETY: a half is touched by one thread at a time: the recording thread
// only the half it read from `active` (and acknowledged in `ack` before
// touching it); the writer only a half that `active` no longer names and
// that `ack` has moved away from (Release/Acquire on `ack` orders the
// loop's last writes to it before the writer's reads). See the module docs.
unsafe impl Sync for Halves {}
// SAFETY: the histograms are plain owned data; access is governed as above.
unsafe impl Send for Halves {}

/// Records into one live histogram from the real-time thread. Not `Send`:
/// every slot of one set is used from the thread that created the set.
pub struct LiveSlot {
    shared: Arc<Halves>,
    id: usize,
    _one_thread: PhantomData<*const ()>,
}

impl std::fmt::Debug for LiveSlot {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LiveSlot").field("id", &self.id).finish()
    }
}

impl LiveSlot {
    #[inline]
    pub fn record(&self, value_ns: u64) {
        let i = self.shared.active.load(Ordering::Acquire);
        self.shared.ack.store(i, Ordering::Release);
        if let Some(half) = self.shared.halves.get(i)
            && let Some(cell) = half.get(self.id)
        {
            // SAFETY: half `i` was named by `active` after the writer last
            // released it, and `ack = i` tells the writer we may touch it;
            // this thread is the only recorder and holds no other reference.
            unsafe { (*cell.get()).record(value_ns) }
        }
    }
}

/// The counters the loop publishes, read by the writer: one atomic per
/// counter of the [`Counters`] the process started with (its hops and link
/// directions), in [`Counters::visit`] order.
#[derive(Debug)]
pub struct LiveCounters {
    layout: Counters,
    names: Vec<CounterName>,
    vals: Vec<AtomicU64>,
}

impl LiveCounters {
    /// `layout`: which hops and directions the process has (values unused).
    pub fn new(layout: Counters) -> Self {
        let mut names = Vec::new();
        let mut c = layout;
        c.visit(&mut |n, _| names.push(n));
        let vals = names.iter().map(|_| AtomicU64::new(0)).collect();
        Self {
            layout,
            names,
            vals,
        }
    }

    /// Stores `c`; a counter the layout lacks is dropped. Allocates nothing.
    #[inline]
    pub fn store(&self, c: &Counters) {
        let mut c = *c;
        let mut i = 0;
        c.visit(&mut |n, v| {
            if self.names.get(i) == Some(&n) {
                if let Some(a) = self.vals.get(i) {
                    a.store(*v, Ordering::Relaxed);
                }
                i += 1;
            }
        });
    }

    /// The counters now.
    pub fn load(&self) -> Counters {
        let mut c = self.layout;
        let mut vals = self.vals.iter();
        c.visit(&mut |_, v| *v = vals.next().map_or(0, |a| a.load(Ordering::Relaxed)));
        c
    }

    /// Loop cycles so far.
    pub fn cycles(&self) -> u64 {
        self.load().cycles
    }
}

/// The loop's end of the live statistics.
pub struct LiveSide {
    halves: Arc<Halves>,
    pub counters: Arc<LiveCounters>,
}

impl std::fmt::Debug for LiveSide {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LiveSide").finish_non_exhaustive()
    }
}

/// The writer's end.
pub struct LiveReader {
    halves: Arc<Halves>,
    pub counters: Arc<LiveCounters>,
    /// A flip not yet acknowledged by the loop (retried next interval).
    pending: Option<usize>,
}

impl std::fmt::Debug for LiveReader {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LiveReader").finish_non_exhaustive()
    }
}

/// Attaches a live half pair to each of `hists` and creates the counters
/// of `layout`'s hops. Call from the loop thread, before the loop.
pub fn live(
    hists: &mut [&mut Hist],
    layout: Counters,
) -> Result<(LiveSide, LiveReader), TelemetryError> {
    let half = || -> Result<Vec<UnsafeCell<LatencyHistogram>>, TelemetryError> {
        hists
            .iter()
            .map(|h| new_hist(h.cum().name(), h.cum().max_ns()).map(UnsafeCell::new))
            .collect()
    };
    let halves = Arc::new(Halves {
        halves: [half()?, half()?],
        active: AtomicUsize::new(0),
        ack: AtomicUsize::new(0),
    });
    for (id, h) in hists.iter_mut().enumerate() {
        h.attach(LiveSlot {
            shared: halves.clone(),
            id,
            _one_thread: PhantomData,
        });
    }
    let counters = Arc::new(LiveCounters::new(layout));
    Ok((
        LiveSide {
            halves: halves.clone(),
            counters: counters.clone(),
        },
        LiveReader {
            halves,
            counters,
            pending: None,
        },
    ))
}

impl LiveSide {
    /// Once per cycle, even without a record (idle polls), so a flip is
    /// acknowledged within a poll period.
    #[inline]
    pub fn tick(&self) {
        let i = self.halves.active.load(Ordering::Acquire);
        self.halves.ack.store(i, Ordering::Release);
    }

    /// After the loop: the loop records nothing more; the writer may take both halves.
    pub fn close(&self) {
        self.halves.active.swap(CLOSED, Ordering::AcqRel);
        self.halves.ack.store(CLOSED, Ordering::Release);
    }
}

impl LiveReader {
    /// Names of the live histograms, in attach order.
    pub fn hist_names(&self) -> Vec<(String, u64)> {
        self.halves.halves[0]
            .iter()
            .map(|c| {
                // SAFETY: only name and bounds are read; they never change.
                let h = unsafe { &*c.get() };
                (h.name().to_string(), h.max_ns())
            })
            .collect()
    }

    /// Flips the halves and waits (up to `wait_ns`, polling) for the loop to
    /// leave the old one, then hands each of its histograms (in attach
    /// order) to `f` and resets them. False when the loop did not
    /// acknowledge in time (the flip is retried next call) or is closed.
    pub fn take_interval(
        &mut self,
        wait_ns: u64,
        f: &mut dyn FnMut(usize, &LatencyHistogram),
    ) -> bool {
        let h = &*self.halves;
        let old = match self.pending {
            Some(old) => old,
            None => {
                let cur = h.active.load(Ordering::Acquire);
                if cur == CLOSED {
                    return false;
                }
                if h.active
                    .compare_exchange(cur, 1 - cur, Ordering::AcqRel, Ordering::Acquire)
                    .is_err()
                {
                    return false;
                }
                self.pending = Some(cur);
                cur
            }
        };
        let deadline = rt::now_ns().saturating_add(wait_ns);
        loop {
            let ack = h.ack.load(Ordering::Acquire);
            if ack == 1 - old {
                break;
            }
            if ack == CLOSED || rt::now_ns() > deadline {
                return false;
            }
            std::thread::sleep(std::time::Duration::from_micros(200));
        }
        self.pending = None;
        self.drain_half(old, f);
        true
    }

    /// After [`LiveSide::close`]: both halves, merged, as the last interval.
    pub fn take_last(&mut self, f: &mut dyn FnMut(usize, &LatencyHistogram)) {
        let h = &*self.halves;
        if h.ack.load(Ordering::Acquire) != CLOSED {
            return;
        }
        for id in 0..h.halves[0].len() {
            // SAFETY: closed: the loop touches neither half any more.
            let (a, b) = unsafe { (&mut *h.halves[0][id].get(), &mut *h.halves[1][id].get()) };
            a.merge(b);
            b.reset();
            f(id, a);
            a.reset();
        }
    }

    fn drain_half(&mut self, i: usize, f: &mut dyn FnMut(usize, &LatencyHistogram)) {
        let Some(half) = self.halves.halves.get(i) else {
            return;
        };
        for (id, cell) in half.iter().enumerate() {
            // SAFETY: half `i` is not named by `active` and the loop
            // acknowledged leaving it: the writer owns it until it flips back.
            let h = unsafe { &mut *cell.get() };
            f(id, h);
            h.reset();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::hist::MAX_LATENCY_NS;

    #[test]
    fn every_record_lands_in_exactly_one_interval() {
        let mut a = Hist::new("t_a", MAX_LATENCY_NS).unwrap();
        let mut b = Hist::new("t_b", MAX_LATENCY_NS).unwrap();
        let (side, mut reader) = live(&mut [&mut a, &mut b], Counters::default()).unwrap();
        let stop = Arc::new(std::sync::atomic::AtomicBool::new(false));
        let stop2 = stop.clone();
        let writer = std::thread::spawn(move || {
            let mut counts = [0u64; 2];
            let mut intervals = 0;
            while !stop2.load(Ordering::Acquire) {
                if reader.take_interval(50_000_000, &mut |id, h| counts[id] += h.count()) {
                    intervals += 1;
                }
                std::thread::sleep(std::time::Duration::from_millis(5));
            }
            // The loop closed before `stop` was set.
            reader.take_last(&mut |id, h| counts[id] += h.count());
            (counts, intervals, reader.counters.cycles())
        });
        let until = rt::now_ns() + 100_000_000;
        let mut n = 0u64;
        while rt::now_ns() < until {
            n += 1;
            a.record(1000 + n % 100);
            if n.is_multiple_of(3) {
                b.record(50_000);
            }
            side.counters.store(&Counters {
                cycles: n,
                ..Counters::default()
            });
            side.tick();
        }
        side.close();
        stop.store(true, Ordering::Release);
        let (counts, intervals, counter) = writer.join().unwrap();
        assert!(intervals >= 3, "{intervals}");
        assert_eq!(counts, [n, n / 3]);
        assert_eq!(a.cum().count(), n);
        assert_eq!(counter, n);
    }
}
