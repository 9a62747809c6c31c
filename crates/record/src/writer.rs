//! The non-real-time side of a process: one writer thread that, while the
//! loop runs,
//! - drains the telemetry ring into the process's CSV every flush interval
//!   (so a `kill -9` loses at most the rows of one flush interval plus what
//!   the ring held), and
//! - every live interval takes the interval histograms, appends them to the
//!   `.hlog`, folds them into its cumulative copies and rewrites
//!   `<role>-snapshot.json` (counters, resident set, the loop thread's minor
//!   faults, cumulative percentiles).
//!
//! It runs below the loop's priority (SCHED_OTHER unless the config names a
//! lower SCHED_FIFO priority) on the core the config names, so its IO never
//! competes with the loop. Its own allocations are its own: the loop's
//! steady-state counts are per thread.

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, SystemTime};

use protocol::Role;
use rt::{LatencyHistogram, RtRequest};
use serde::Serialize as SerializeRow;
use serde::{Deserialize, Serialize};

use crate::RecordError;
use crate::csv::CsvSink;
use crate::files::{result_path, snapshot_path, write_json_atomic};
use crate::hist::new_hist;
use crate::live::LiveReader;
use crate::result::WriterRt;
use crate::ring::Consumer;

/// Where rows go: something the writer drains periodically.
pub trait RowDrain: Send {
    /// Moves every row waiting in the ring to the file; returns how many.
    fn drain(&mut self) -> Result<u64, RecordError>;
    /// Rows written, rows the loop dropped (ring full).
    fn counts(&self) -> (u64, u64);
    fn capacity(&self) -> u64;
}

/// A telemetry ring drained into a CSV file.
#[derive(Debug)]
pub struct CsvRows<R: Copy + SerializeRow + Default + Send> {
    ring: Consumer<R>,
    sink: CsvSink<R>,
}

impl<R: Copy + SerializeRow + Default + Send> CsvRows<R> {
    /// Creates the CSV (header written now).
    pub fn open(ring: Consumer<R>, path: PathBuf) -> Result<Self, RecordError> {
        Ok(Self {
            ring,
            sink: CsvSink::open(path)?,
        })
    }
}

impl<R: Copy + SerializeRow + Default + Send> RowDrain for CsvRows<R> {
    fn drain(&mut self) -> Result<u64, RecordError> {
        let mut err = None;
        let sink = &mut self.sink;
        let n = self.ring.drain(|r| {
            if err.is_none()
                && let Err(e) = sink.push(r)
            {
                err = Some(e);
            }
        });
        match err {
            Some(e) => Err(e),
            None => {
                sink.flush()?;
                Ok(n as u64)
            }
        }
    }

    fn counts(&self) -> (u64, u64) {
        (self.sink.rows(), self.ring.dropped())
    }

    fn capacity(&self) -> u64 {
        self.ring.capacity() as u64
    }
}

/// How the writer runs.
#[derive(Debug, Clone)]
pub struct WriterSpec {
    pub role: Role,
    pub incarnation: u32,
    pub dir: PathBuf,
    /// Rows are moved from the ring to the file this often.
    pub flush_interval_s: f64,
    /// Interval histograms and the snapshot, this often.
    pub live_interval_s: f64,
    /// The writer thread's scheduling: core, and a SCHED_FIFO priority
    /// below the loop's (None: SCHED_OTHER).
    pub rt: RtRequest,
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

/// Everything the writer reports when it ends.
#[derive(Debug, Clone, Default)]
pub struct WriterEnd {
    pub live: LiveEnd,
    pub rows_written: u64,
    pub rows_dropped: u64,
    pub ring_capacity: u64,
    pub rt: WriterRt,
    /// IO errors met (first few), reported as warnings by the process.
    pub errors: Vec<String>,
}

#[derive(Debug, Default)]
struct Shared {
    start_at_ns: AtomicU64,
    loop_tid: AtomicU64,
    done: AtomicBool,
}

/// The running writer thread.
#[derive(Debug)]
pub struct Writer {
    shared: Arc<Shared>,
    handle: Option<JoinHandle<WriterEnd>>,
}

impl Writer {
    /// Starts the thread. It applies `spec.rt` to itself, then waits for
    /// [`Writer::started`].
    pub fn start(
        spec: WriterSpec,
        live: LiveReader,
        rows: Option<Box<dyn RowDrain>>,
    ) -> Result<Self, RecordError> {
        let shared = Arc::new(Shared::default());
        let s2 = shared.clone();
        let name = format!("{}-writer", spec.role.name());
        let handle = std::thread::Builder::new()
            .name(name)
            .spawn(move || writer_main(&spec, live, rows, &s2))
            .map_err(|e| RecordError::Thread(e.to_string()))?;
        Ok(Self {
            shared,
            handle: Some(handle),
        })
    }

    /// The run's timeline is known; call from the loop thread (its tid is
    /// recorded for the snapshots' fault counts).
    pub fn started(&self, start_at_ns: u64) {
        // SAFETY: gettid has no preconditions.
        let tid = unsafe { libc::gettid() };
        self.shared
            .loop_tid
            .store(u64::try_from(tid).unwrap_or(0), Ordering::Relaxed);
        self.shared
            .start_at_ns
            .store(start_at_ns.max(1), Ordering::Release);
        if let Some(h) = &self.handle {
            h.thread().unpark();
        }
    }

    /// After the loop closed its live side: the writer drains the last rows,
    /// takes the last interval, writes its final snapshot and ends.
    pub fn finish(mut self) -> WriterEnd {
        self.shared.done.store(true, Ordering::Release);
        let Some(h) = self.handle.take() else {
            return WriterEnd::default();
        };
        h.thread().unpark();
        h.join().unwrap_or_else(|_| WriterEnd {
            errors: vec!["the writer thread panicked".into()],
            ..WriterEnd::default()
        })
    }
}

impl Drop for Writer {
    fn drop(&mut self) {
        // A loop that failed before `finish`: stop the thread anyway.
        self.shared.done.store(true, Ordering::Release);
        if let Some(h) = self.handle.take() {
            h.thread().unpark();
            let _ = h.join();
        }
    }
}

/// Parks until `t_ns` (CLOCK_MONOTONIC) or `done`.
fn park_until(t_ns: u64, shared: &Shared) {
    loop {
        let now = rt::now_ns();
        if shared.done.load(Ordering::Acquire) || now >= t_ns {
            return;
        }
        std::thread::park_timeout(Duration::from_nanos(t_ns - now));
    }
}

struct Run<'a> {
    spec: &'a WriterSpec,
    live: LiveReader,
    rows: Option<Box<dyn RowDrain>>,
    cums: Vec<LatencyHistogram>,
    hlog: Option<rt::HlogWriter>,
    tid: u64,
    t0: u64,
    last_t_s: f64,
    end: WriterEnd,
    rt_faults0: Option<u64>,
    snapshots: u64,
}

fn writer_main(
    spec: &WriterSpec,
    live: LiveReader,
    rows: Option<Box<dyn RowDrain>>,
    shared: &Shared,
) -> WriterEnd {
    // File IO and JSON allocate: from the system allocator, never from the
    // loop's pre-faulted pool.
    rtalloc::bypass_pool();
    let applied = rt::apply(&spec.rt);
    let rt = WriterRt {
        requested_core: spec.rt.core,
        requested_priority: spec.rt.priority.unwrap_or(0),
        policy: applied.policy,
        priority: applied.priority,
        core: applied.core,
    };
    let cums = live
        .hist_names()
        .iter()
        .filter_map(|(n, max)| new_hist(n, *max).ok())
        .collect();
    let mut run = Run {
        spec,
        live,
        rows,
        cums,
        hlog: None,
        tid: 0,
        t0: 0,
        last_t_s: 0.0,
        end: WriterEnd {
            live: LiveEnd {
                interval_s: spec.live_interval_s,
                ..LiveEnd::default()
            },
            rt,
            ..WriterEnd::default()
        },
        rt_faults0: None,
        snapshots: 0,
    };
    for n in applied.not_applied {
        run.error(format!("writer thread: not applied: {n}"));
    }
    // Wait for the start (or the end, if the run never started).
    while shared.start_at_ns.load(Ordering::Acquire) == 0 && !shared.done.load(Ordering::Acquire) {
        std::thread::park_timeout(Duration::from_millis(10));
    }
    run.t0 = shared.start_at_ns.load(Ordering::Acquire);
    run.tid = shared.loop_tid.load(Ordering::Relaxed);
    if run.t0 != 0 {
        let path = result_path(&spec.dir, spec.role, spec.incarnation, "hlog");
        match rt::HlogWriter::new(&path, wall_time_of(run.t0)) {
            Ok(w) => run.hlog = Some(w),
            Err(e) => run.error(format!("{}: {e}", path.display())),
        }
        let flush_ns = secs_ns(spec.flush_interval_s);
        let live_ns = secs_ns(spec.live_interval_s);
        let (mut next_flush, mut next_live) = (run.t0, run.t0.saturating_add(live_ns));
        loop {
            park_until(next_flush.min(next_live), shared);
            if shared.done.load(Ordering::Acquire) {
                break;
            }
            let now = rt::now_ns();
            if now >= next_flush {
                run.drain_rows();
                next_flush = now.saturating_add(flush_ns);
            }
            if now >= next_live {
                let t_s = now.saturating_sub(run.t0) as f64 * 1e-9;
                run.interval(t_s);
                run.snapshot(t_s, false);
                next_live = next_live.saturating_add(live_ns).max(now);
            }
        }
        // The loop has closed its live side and pushes no more rows.
        run.drain_rows();
        let t_s = rt::now_ns().saturating_sub(run.t0) as f64 * 1e-9;
        run.last_interval(t_s);
        run.snapshot(t_s, true);
        if let Some(w) = run.hlog.as_mut()
            && let Err(e) = w.flush()
        {
            let msg = e.to_string();
            run.error(msg);
        }
    }
    if let Some(r) = &run.rows {
        let (w, d) = r.counts();
        run.end.rows_written = w;
        run.end.rows_dropped = d;
        run.end.ring_capacity = r.capacity();
    }
    run.end
}

fn secs_ns(s: f64) -> u64 {
    if s.is_finite() && s > 0.0 {
        (s * 1e9) as u64
    } else {
        1_000_000_000
    }
}

impl Run<'_> {
    fn error(&mut self, e: String) {
        if self.end.errors.len() < 8 {
            self.end.errors.push(e);
        }
    }

    fn drain_rows(&mut self) {
        if let Some(r) = self.rows.as_mut()
            && let Err(e) = r.drain()
        {
            let msg = e.to_string();
            self.error(msg);
        }
    }

    fn write_hist(&mut self, id: usize, h: &LatencyHistogram, t_s: f64) {
        if let Some(w) = self.hlog.as_mut() {
            let dur = (t_s - self.last_t_s).max(0.0);
            if let Err(e) = w.write_interval(h, self.last_t_s.max(0.0), dur, Some(h.name())) {
                let msg = e.to_string();
                self.error(msg);
            }
        }
        if let Some(c) = self.cums.get_mut(id) {
            c.merge(h);
        }
    }

    fn interval(&mut self, t_s: f64) {
        let mut parts: Vec<(usize, LatencyHistogram)> = Vec::new();
        // Copy out under the flip (the reader resets the half after).
        let took = self.live.take_interval(500_000_000, &mut |id, h| {
            parts.push((id, h.clone()));
        });
        if took {
            for (id, h) in &parts {
                self.write_hist(*id, h, t_s);
            }
            self.last_t_s = t_s;
            self.end.live.intervals += 1;
        }
    }

    fn last_interval(&mut self, t_s: f64) {
        let mut parts: Vec<(usize, LatencyHistogram)> = Vec::new();
        self.live
            .take_last(&mut |id, h| parts.push((id, h.clone())));
        for (id, h) in &parts {
            self.write_hist(*id, h, t_s);
        }
        self.last_t_s = t_s;
        self.end.live.intervals += 1;
    }

    fn snapshot(&mut self, t_s: f64, last: bool) {
        self.snapshots += 1;
        let rss = rt::proc_stats::rss_kib();
        let faults = thread_minor_faults(self.tid);
        let l = &mut self.end.live;
        if self.snapshots == 2 || (last && l.rss_kib_start.is_none()) {
            l.rss_kib_start = rss;
            l.rss_start_t_s = t_s;
            self.rt_faults0 = faults;
        }
        if last {
            l.rss_kib_end = rss;
        }
        l.rss_kib_max = l.rss_kib_max.max(rss);
        l.rt_minor_faults = faults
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
        let counters: serde_json::Map<String, serde_json::Value> = self
            .live
            .counters
            .snapshot()
            .map(|(n, v)| (n.to_string(), v.into()))
            .collect();
        let (rows_written, rows_dropped) = self.rows.as_ref().map_or((0, 0), |r| r.counts());
        let snap = serde_json::json!({
            "role": self.spec.role,
            "pid": std::process::id(),
            "incarnation": self.spec.incarnation,
            "final": last,
            "t_s": t_s,
            "intervals": l.intervals,
            "counters": counters,
            "rows_written": rows_written,
            "rows_dropped": rows_dropped,
            "rss_kib": rss,
            "rss_kib_start": l.rss_kib_start,
            "rss_kib_max": l.rss_kib_max,
            "rt_minor_faults": l.rt_minor_faults,
            "hists_us": hists,
        });
        let path = snapshot_path(&self.spec.dir, self.spec.role);
        if let Err(e) = write_json_atomic(&path, &snap) {
            self.error(e.to_string());
        }
    }
}

/// Wall-clock time of the CLOCK_MONOTONIC instant `t_ns`.
pub fn wall_time_of(t_ns: u64) -> SystemTime {
    let now_mono = rt::now_ns();
    let now = SystemTime::now();
    if t_ns >= now_mono {
        now + Duration::from_nanos(t_ns - now_mono)
    } else {
        now - Duration::from_nanos(now_mono - t_ns)
    }
}

/// Minor faults of thread `tid` of this process (`/proc/self/task/TID/stat`,
/// field 10), read by the writer about the loop thread.
pub fn thread_minor_faults(tid: u64) -> Option<u64> {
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
    use crate::hist::{Hist, MAX_LATENCY_NS};
    use crate::live::live;
    use crate::ring::ring;

    #[derive(Debug, Clone, Copy, Default, Serialize, Deserialize, PartialEq)]
    struct Row {
        t_s: f64,
    }

    #[test]
    fn streams_rows_and_intervals_while_the_loop_runs() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().to_path_buf();
        let mut h = Hist::new("t_wake", MAX_LATENCY_NS).unwrap();
        let (side, reader) = live(&mut [&mut h], vec!["cycles".into()]).unwrap();
        let (mut tx, rx) = ring::<Row>(64);
        let csv = result_path(&dir, Role::Master, 0, "csv");
        let rows = CsvRows::open(rx, csv.clone()).unwrap();
        let spec = WriterSpec {
            role: Role::Master,
            incarnation: 0,
            dir: dir.clone(),
            flush_interval_s: 0.005,
            live_interval_s: 0.02,
            rt: RtRequest::default(),
        };
        let w = Writer::start(spec, reader, Some(Box::new(rows))).unwrap();
        w.started(rt::now_ns());
        let mut n = 0u64;
        let until = rt::now_ns() + 120_000_000;
        let mut flushed_mid_run = false;
        while rt::now_ns() < until {
            n += 1;
            tx.push(Row { t_s: n as f64 });
            h.record(1000);
            side.counters.set(0, n);
            side.tick();
            std::thread::sleep(Duration::from_micros(500));
            if n == 150 {
                // Rows reach the file while the loop runs, not at its end.
                let got = crate::csv::read_rows::<Row, Row>(&csv).unwrap();
                flushed_mid_run = got.rows.len() > 50;
            }
        }
        side.close();
        let end = w.finish();
        assert!(flushed_mid_run);
        assert!(end.errors.is_empty(), "{:?}", end.errors);
        assert_eq!(end.rows_written + end.rows_dropped, n);
        let got = crate::csv::read_rows::<Row, Row>(&csv).unwrap();
        assert_eq!(got.rows.len() as u64, end.rows_written);
        assert!(end.live.intervals >= 3, "{:?}", end.live);
        let snap: serde_json::Value =
            crate::files::read_json(&snapshot_path(&dir, Role::Master)).unwrap();
        assert_eq!(snap["final"], true);
        assert_eq!(snap["counters"]["cycles"], n);
        assert_eq!(snap["hists_us"]["t_wake"]["count"], n);
        let hlog = std::fs::read_to_string(result_path(&dir, Role::Master, 0, "hlog")).unwrap();
        let intervals = hlog
            .lines()
            .filter(|l| l.starts_with("Tag=t_wake,"))
            .count();
        assert_eq!(intervals as u64, end.live.intervals);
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
