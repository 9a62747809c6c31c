//! Live results while a process runs: its counters and interval histograms,
//! written every interval by a non-real-time writer thread of the same
//! process (`<role>-snapshot.json`, and one interval per histogram appended
//! to `<role>-<inc>.hlog`), so a run killed at hour 3 still leaves its data.
//!
//! The real-time thread neither locks nor allocates for this:
//! - counters are `AtomicU64`s it stores with `Relaxed` once per cycle;
//! - each histogram has two halves; the loop records into the half named by
//!   `active` and acknowledges it in `ack` (one load and one store per
//!   record). The writer flips `active` with a CAS and waits until `ack`
//!   shows the new half: from then on the loop never touches the old half
//!   (same-thread loads of `active` cannot go back), so the writer reads it,
//!   appends it to the `.hlog`, merges it into its own cumulative copy and
//!   resets it before flipping back to it one interval later.
//! - at the end the loop closes the halves (`CLOSED`), after which neither
//!   half is touched by it and the writer takes the last interval.
//!
//! Live mode is off unless the process is given an interval
//! ([`ProcessOpts::live_interval_s`], or the [`LIVE_ENV`] variable that
//! `telepass soak` sets for its children): the writer's allocations reach
//! the system allocator, which a plain run's steady state must not show.

use std::cell::UnsafeCell;
use std::marker::PhantomData;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::thread::JoinHandle;

use rt::LatencyHistogram;
use serde::{Deserialize, Serialize};

use crate::stats::Hist;
use crate::{ProcessOpts, RuntimeError};

/// Environment variable with the live interval in seconds, read by
/// [`ProcessOpts::new`]; `telepass soak` sets it for its children.
pub const LIVE_ENV: &str = "TELEPASS_LIVE_INTERVAL_S";

const CLOSED: usize = 2;

struct Halves {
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

/// Counters the loop publishes each cycle, read by the writer.
#[derive(Debug)]
pub struct LiveCounters {
    names: Vec<String>,
    vals: Vec<AtomicU64>,
}

impl LiveCounters {
    pub fn new(names: &[String]) -> Self {
        Self {
            names: names.to_vec(),
            vals: names.iter().map(|_| AtomicU64::new(0)).collect(),
        }
    }

    #[inline]
    pub fn set(&self, i: usize, v: u64) {
        if let Some(a) = self.vals.get(i) {
            a.store(v, Ordering::Relaxed);
        }
    }

    fn snapshot(&self) -> serde_json::Map<String, serde_json::Value> {
        self.names
            .iter()
            .zip(&self.vals)
            .map(|(n, v)| (n.clone(), v.load(Ordering::Relaxed).into()))
            .collect()
    }
}

#[derive(Debug, Default)]
struct LiveState {
    start_at_ns: AtomicU64,
    done: AtomicBool,
    rt_tid: AtomicU64,
}

/// What the writer measured over the run (memory), kept in the `.seq.json`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct LiveEnd {
    pub interval_s: f64,
    pub intervals: u64,
    /// Resident set at the start of the steady state (the second snapshot:
    /// after the loops' warm-up and the writer's own first interval).
    pub rss_kib_start: Option<u64>,
    pub rss_start_t_s: f64,
    /// Resident set at the last snapshot (after the loop ended).
    pub rss_kib_end: Option<u64>,
    pub rss_kib_max: Option<u64>,
    /// Minor faults of the loop thread between the two RSS readings.
    pub rt_minor_faults: Option<u64>,
}

/// A process's live side: counters always; halves and the writer thread
/// when an interval is set.
pub(crate) struct Live {
    pub counters: Arc<LiveCounters>,
    halves: Option<Arc<Halves>>,
    state: Arc<LiveState>,
    writer: Option<JoinHandle<LiveEnd>>,
}

impl std::fmt::Debug for Live {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Live")
            .field("on", &self.writer.is_some())
            .finish_non_exhaustive()
    }
}

struct WriterCfg {
    role: String,
    incarnation: u32,
    interval_ns: u64,
    hlog: PathBuf,
    snapshot: PathBuf,
}

impl Live {
    /// Call before `rt::apply`, so the writer thread is an ordinary thread
    /// (threads inherit the creator's policy and affinity). Attaches a live
    /// half pair to each of `hists`.
    pub fn start(
        opts: &ProcessOpts,
        role: &str,
        hists: &mut [&mut Hist],
        counter_names: &[String],
    ) -> Result<Self, RuntimeError> {
        let counters = Arc::new(LiveCounters::new(counter_names));
        let state = Arc::new(LiveState::default());
        let Some(interval_s) = opts.live_interval_s.filter(|s| s.is_finite() && *s > 0.0) else {
            return Ok(Self {
                counters,
                halves: None,
                state,
                writer: None,
            });
        };
        let half = || -> Result<Vec<UnsafeCell<LatencyHistogram>>, RuntimeError> {
            hists
                .iter()
                .map(|h| {
                    let c = h.cum();
                    crate::stats::new_hist(c.name(), c.max_ns()).map(UnsafeCell::new)
                })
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
        let mut cums = Vec::new();
        for h in hists.iter() {
            cums.push(crate::stats::new_hist(h.cum().name(), h.cum().max_ns())?);
        }
        let dir = &opts.result_dir;
        let cfg = WriterCfg {
            role: role.to_string(),
            incarnation: opts.incarnation,
            interval_ns: (interval_s * 1e9) as u64,
            hlog: crate::result_path(dir, role, opts.incarnation, "hlog"),
            snapshot: dir.join(format!("{role}-snapshot.json")),
        };
        let (h2, c2, s2) = (halves.clone(), counters.clone(), state.clone());
        let writer = std::thread::Builder::new()
            .name(format!("{role}-live"))
            .spawn(move || writer_main(&cfg, &h2, &c2, &s2, cums))
            .map_err(|e| RuntimeError::Other(format!("live writer thread: {e}")))?;
        Ok(Self {
            counters,
            halves: Some(halves),
            state,
            writer: Some(writer),
        })
    }

    /// The run's timeline is known; call from the loop thread (records its tid).
    pub fn started(&self, start_at_ns: u64) {
        // SAFETY: gettid has no preconditions.
        let tid = unsafe { libc::gettid() };
        self.state
            .rt_tid
            .store(u64::try_from(tid).unwrap_or(0), Ordering::Relaxed);
        self.state
            .start_at_ns
            .store(start_at_ns.max(1), Ordering::Release);
        if let Some(w) = &self.writer {
            w.thread().unpark();
        }
    }

    /// Once per cycle, even without a record (the slave's idle polls), so a
    /// flip is acknowledged within a poll period.
    #[inline]
    pub fn tick(&self) {
        if let Some(h) = &self.halves {
            let i = h.active.load(Ordering::Acquire);
            h.ack.store(i, Ordering::Release);
        }
    }

    /// Stores `vals` in the order of the counter names.
    #[inline]
    pub fn set_all(&self, vals: &[u64]) {
        for (i, v) in vals.iter().enumerate() {
            self.counters.set(i, *v);
        }
    }

    /// After the loop, from the loop thread: closes the halves (the loop
    /// records nothing more), lets the writer take the last interval and
    /// write its final snapshot, and joins it.
    pub fn finish(mut self) -> Option<LiveEnd> {
        if let Some(h) = &self.halves {
            h.active.swap(CLOSED, Ordering::AcqRel);
            h.ack.store(CLOSED, Ordering::Release);
        }
        self.state.done.store(true, Ordering::Release);
        let w = self.writer.take()?;
        w.thread().unpark();
        match w.join() {
            Ok(end) => Some(end),
            Err(_) => {
                eprintln!("warning: the live writer thread panicked");
                None
            }
        }
    }
}

/// Waits (parked, wakeable by `unpark`) until `t_ns` or `done`.
fn park_until(t_ns: u64, state: &LiveState) {
    loop {
        let now = rt::now_ns();
        if state.done.load(Ordering::Acquire) || now >= t_ns {
            return;
        }
        std::thread::park_timeout(std::time::Duration::from_nanos(t_ns - now));
    }
}

/// Flips the halves and waits (bounded) for the loop to leave the old one.
/// Returns the half now owned by the writer, or `None` if closed or the
/// loop did not acknowledge in time (it will be taken next interval).
fn take_half(h: &Halves, pending: &mut Option<usize>, state: &LiveState) -> Option<usize> {
    let old = match *pending {
        Some(old) => old,
        None => {
            let cur = h.active.load(Ordering::Acquire);
            if cur == CLOSED {
                return None;
            }
            h.active
                .compare_exchange(cur, 1 - cur, Ordering::AcqRel, Ordering::Acquire)
                .ok()?;
            *pending = Some(cur);
            cur
        }
    };
    let deadline = rt::now_ns() + 500_000_000;
    loop {
        let ack = h.ack.load(Ordering::Acquire);
        if ack == 1 - old {
            *pending = None;
            return Some(old);
        }
        if ack == CLOSED || state.done.load(Ordering::Acquire) || rt::now_ns() > deadline {
            return None;
        }
        std::thread::park_timeout(std::time::Duration::from_micros(200));
    }
}

struct WriterRun<'a> {
    cfg: &'a WriterCfg,
    cums: Vec<LatencyHistogram>,
    hlog: Option<rt::HlogWriter>,
    last_t_s: f64,
    end: LiveEnd,
    rt_faults0: Option<u64>,
    snapshots: u64,
}

fn writer_main(
    cfg: &WriterCfg,
    h: &Halves,
    counters: &LiveCounters,
    state: &LiveState,
    cums: Vec<LatencyHistogram>,
) -> LiveEnd {
    // Wait for the start command (or the end, if the run never started).
    while state.start_at_ns.load(Ordering::Acquire) == 0 && !state.done.load(Ordering::Acquire) {
        std::thread::park_timeout(std::time::Duration::from_millis(10));
    }
    let t0 = state.start_at_ns.load(Ordering::Acquire);
    let mut run = WriterRun {
        cfg,
        cums,
        hlog: None,
        last_t_s: 0.0,
        end: LiveEnd {
            interval_s: cfg.interval_ns as f64 * 1e-9,
            ..LiveEnd::default()
        },
        rt_faults0: None,
        snapshots: 0,
    };
    if t0 == 0 {
        return run.end;
    }
    match rt::HlogWriter::new(&cfg.hlog, crate::common::wall_time_of(t0)) {
        Ok(w) => run.hlog = Some(w),
        Err(e) => eprintln!("{}: warning: live .hlog not written: {e}", cfg.role),
    }
    let tid = state.rt_tid.load(Ordering::Relaxed);
    let mut pending = None;
    let mut k = 1u64;
    loop {
        park_until(t0.saturating_add(k.saturating_mul(cfg.interval_ns)), state);
        if state.done.load(Ordering::Acquire) {
            break;
        }
        k += 1;
        let t_s = rt::now_ns().saturating_sub(t0) as f64 * 1e-9;
        if let Some(i) = take_half(h, &mut pending, state) {
            run.interval(h, &[i], t_s);
        }
        run.snapshot(counters, tid, t_s, false);
    }
    // Closed: neither half is touched by the loop any more.
    let t_s = rt::now_ns().saturating_sub(t0) as f64 * 1e-9;
    run.interval(h, &[0, 1], t_s);
    run.snapshot(counters, tid, t_s, true);
    if let Some(w) = run.hlog.as_mut()
        && let Err(e) = w.flush()
    {
        eprintln!("{}: warning: live .hlog: {e}", cfg.role);
    }
    run.end
}

impl WriterRun<'_> {
    /// Appends the interval `[last_t_s, t_s]` made of `halves` (owned by the
    /// writer now), merges it into the cumulative copies and resets it.
    fn interval(&mut self, h: &Halves, halves: &[usize], t_s: f64) {
        for id in 0..self.cums.len() {
            let mut parts: Vec<&mut LatencyHistogram> = Vec::new();
            for &i in halves {
                if let Some(cell) = h.halves.get(i).and_then(|v| v.get(id)) {
                    // SAFETY: half `i` is not named by `active` and the loop
                    // acknowledged leaving it (or closed): the writer owns it.
                    parts.push(unsafe { &mut *cell.get() });
                }
            }
            let Some((first, rest)) = parts.split_first_mut() else {
                continue;
            };
            for p in rest.iter_mut() {
                first.merge(p);
                p.reset();
            }
            if let Some(w) = self.hlog.as_mut() {
                let tag = first.name().to_string();
                let dur = (t_s - self.last_t_s).max(0.0);
                if let Err(e) = w.write_interval(first, self.last_t_s.max(0.0), dur, Some(&tag)) {
                    eprintln!("{}: warning: live .hlog: {e}", self.cfg.role);
                }
            }
            if let Some(c) = self.cums.get_mut(id) {
                c.merge(first);
            }
            first.reset();
        }
        if let Some(w) = self.hlog.as_mut() {
            let _ = w.flush();
        }
        self.last_t_s = t_s;
        self.end.intervals += 1;
    }

    fn snapshot(&mut self, counters: &LiveCounters, tid: u64, t_s: f64, last: bool) {
        self.snapshots += 1;
        let rss = rt::proc_stats::rss_kib();
        let faults = thread_minor_faults(tid);
        if self.snapshots == 2 || (last && self.end.rss_kib_start.is_none()) {
            self.end.rss_kib_start = rss;
            self.end.rss_start_t_s = t_s;
            self.rt_faults0 = faults;
        }
        if last {
            self.end.rss_kib_end = rss;
        }
        self.end.rss_kib_max = self.end.rss_kib_max.max(rss);
        self.end.rt_minor_faults = faults
            .zip(self.rt_faults0)
            .map(|(b, a)| b.saturating_sub(a));
        let hists: serde_json::Map<String, serde_json::Value> = self
            .cums
            .iter()
            .map(|c| {
                let v = serde_json::to_value(c.summary_us()).unwrap_or_default();
                (c.name().to_string(), v)
            })
            .collect();
        let snap = serde_json::json!({
            "role": self.cfg.role,
            "pid": std::process::id(),
            "incarnation": self.cfg.incarnation,
            "final": last,
            "t_s": t_s,
            "intervals": self.end.intervals,
            "counters": counters.snapshot(),
            "rss_kib": rss,
            "rss_kib_start": self.end.rss_kib_start,
            "rss_kib_max": self.end.rss_kib_max,
            "rt_minor_faults": self.end.rt_minor_faults,
            "hists_us": hists,
        });
        if let Err(e) = write_atomic(&self.cfg.snapshot, &snap) {
            eprintln!("{}: warning: snapshot: {e}", self.cfg.role);
        }
    }
}

/// Writes JSON to `path` through a temporary file and a rename, so a reader
/// never sees half a file.
pub(crate) fn write_atomic(path: &Path, v: &serde_json::Value) -> Result<(), RuntimeError> {
    let text = serde_json::to_string_pretty(v).map_err(|source| RuntimeError::Json {
        path: path.to_path_buf(),
        source,
    })?;
    let tmp = path.with_extension("json.tmp");
    std::fs::write(&tmp, text + "\n").map_err(|e| RuntimeError::io(&tmp, e))?;
    std::fs::rename(&tmp, path).map_err(|e| RuntimeError::io(path, e))
}

/// Minor faults of thread `tid` of this process (`/proc/self/task/TID/stat`,
/// field 10), read by the writer about the loop thread.
pub(crate) fn thread_minor_faults(tid: u64) -> Option<u64> {
    if tid == 0 {
        return None;
    }
    let text = std::fs::read_to_string(format!("/proc/self/task/{tid}/stat")).ok()?;
    // Fields after the parenthesised command name start at field 3 (state).
    let rest = &text[text.rfind(')')? + 1..];
    rest.split_whitespace().nth(7)?.parse().ok()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::stats::MAX_LATENCY_NS;

    fn opts(dir: &Path, interval_s: Option<f64>) -> ProcessOpts {
        ProcessOpts {
            live_interval_s: interval_s,
            ..ProcessOpts::new(ptdpc::PcMode::Off, "unused", dir)
        }
    }

    #[test]
    fn off_without_an_interval() {
        let dir = std::env::temp_dir().join(format!("telepass-live-off-{}", std::process::id()));
        let mut h = Hist::new("x", MAX_LATENCY_NS).unwrap();
        let live = Live::start(&opts(&dir, None), "t", &mut [&mut h], &["a".into()]).unwrap();
        h.record(5);
        live.set_all(&[3]);
        assert_eq!(h.cum().count(), 1);
        assert!(live.finish().is_none());
    }

    #[test]
    fn writer_takes_intervals_without_losing_records() {
        let dir = std::env::temp_dir().join(format!("telepass-live-on-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let mut a = Hist::new("t_a", MAX_LATENCY_NS).unwrap();
        let mut b = Hist::new("t_b", MAX_LATENCY_NS).unwrap();
        let live = Live::start(
            &opts(&dir, Some(0.02)),
            "t",
            &mut [&mut a, &mut b],
            &["n".into()],
        )
        .unwrap();
        live.started(rt::now_ns());
        // Record for ~0.15 s (several intervals), then close.
        let until = rt::now_ns() + 150_000_000;
        let mut n = 0u64;
        while rt::now_ns() < until {
            n += 1;
            a.record(1000 + n % 100);
            if n.is_multiple_of(3) {
                b.record(50_000);
            }
            live.set_all(&[n]);
            live.tick();
        }
        let end = live.finish().unwrap();
        assert!(end.intervals >= 3, "{end:?}");
        assert!(end.rss_kib_end.is_some_and(|r| r > 0));
        let snap: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("t-snapshot.json")).unwrap())
                .unwrap();
        assert_eq!(snap["final"], true);
        assert_eq!(snap["counters"]["n"], n);
        // Every record reached exactly one interval: the live cumulative
        // counts equal the recorders' own.
        assert_eq!(snap["hists_us"]["t_a"]["count"], n);
        assert_eq!(snap["hists_us"]["t_b"]["count"], n / 3);
        assert_eq!(a.cum().count(), n);
        let hlog = std::fs::read_to_string(dir.join("t-0.hlog")).unwrap();
        let intervals = hlog.lines().filter(|l| l.starts_with("Tag=t_a,")).count();
        assert_eq!(intervals as u64, end.intervals, "{hlog}");
    }

    #[test]
    fn minor_faults_of_this_thread_are_readable() {
        // SAFETY: no preconditions.
        let tid = u64::try_from(unsafe { libc::gettid() }).unwrap();
        let f = thread_minor_faults(tid).unwrap();
        let again = thread_minor_faults(tid).unwrap();
        assert!(again >= f);
        assert!(thread_minor_faults(0).is_none());
    }
}
