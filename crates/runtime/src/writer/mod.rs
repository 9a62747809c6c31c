//! The non-real-time side of a process: one writer thread that, while the
//! loop runs,
//! - drains the telemetry ring into the process's CSV every flush interval
//!   (so a `kill -9` loses at most the rows of one flush interval plus what
//!   the ring held), and hands the same rows and the tapped samples to a
//!   recording, if any, and to the live frames while a viewer is subscribed
//!   (`frames`);
//! - every stats interval takes the interval histograms and publishes the
//!   interval statistics (`protocol::StatsSample`) for monitors;
//! - every live interval (a whole number of stats intervals) appends the
//!   merged intervals to the `.hlog`, folds them into its cumulative copies
//!   and rewrites `<role>-snapshot.json` (counters, resident set, the loop
//!   thread's minor faults, cumulative percentiles).
//!
//! It runs below the loop's priority (SCHED_OTHER unless the config names a
//! lower SCHED_FIFO priority) on the core the config names, so its IO never
//! competes with the loop. Its allocations bypass the loop's pool.

pub mod frames;
pub mod rows;
pub mod stats;

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, SystemTime};

use protocol::Role;
use rt::{LatencyHistogram, RtRequest};

use crate::RuntimeError;
pub use frames::{FrameFactory, FrameSink, FrameSpec, Frames};
use recording::Recorder;
use results::files::{result_path, snapshot_path};
use results::result::{RecordingEnd, WriterRt};
use results::seqfile::LiveEnd;
use results::snapshot::Snapshot;
pub use rows::{CsvRows, ProbeStat, RowDrain};
pub use stats::{StatsFactory, StatsSink};
use telemetry::hist::new_hist;
use telemetry::live::LiveReader;
use telemetry::tap::TapRx;

/// How the writer runs.
pub struct WriterSpec {
    pub role: Role,
    pub incarnation: u32,
    pub dir: PathBuf,
    /// Rows are moved from the ring to the file this often.
    pub flush_interval_s: f64,
    /// Interval statistics for monitors, this often (the interval
    /// histograms are taken at this period).
    pub stats_interval_s: f64,
    /// `.hlog` intervals and the snapshot, this often (rounded to a whole
    /// number of stats intervals).
    pub live_interval_s: f64,
    /// Where the interval statistics go (None: not published).
    pub stats: Option<StatsFactory>,
    /// The process's recording (None: not recording).
    pub recording: Option<Recorder>,
    /// The lanes' taps: drained into the recording and the live frames.
    pub taps: Vec<TapRx>,
    /// The live frames on `{namespace}/telemetry` (None: not published).
    pub frames: Option<FrameSpec>,
    /// The writer thread's scheduling: core, and a SCHED_FIFO priority
    /// below the loop's (None: SCHED_OTHER).
    pub rt: RtRequest,
}

impl std::fmt::Debug for WriterSpec {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("WriterSpec")
            .field("role", &self.role)
            .field("incarnation", &self.incarnation)
            .field("dir", &self.dir)
            .field("stats", &self.stats.is_some())
            .field("recording", &self.recording.as_ref().map(|r| r.path()))
            .field("frames", &self.frames.is_some())
            .finish_non_exhaustive()
    }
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
    /// What the recording holds, if the process recorded.
    pub recording: Option<RecordingEnd>,
    /// What live viewers were sent, if one ever subscribed.
    pub viewer_frames: Option<results::result::ViewerFrames>,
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
    ) -> Result<Self, RuntimeError> {
        let shared = Arc::new(Shared::default());
        let s2 = shared.clone();
        let name = format!("{}-writer", spec.role.name());
        let handle = std::thread::Builder::new()
            .name(name)
            .spawn(move || writer_main(spec, live, rows, &s2))
            .map_err(|e| RuntimeError::WriterThread(e.to_string()))?;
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
/// The live frames' budget for a flush: this thread's CPU time for half
/// the time since the last flush (at least half a flush interval); past it
/// rows and samples are shed (`frames`), never the CSV's. Of the time
/// since, not of a flush interval: a writer preempted for 0.4 s finds 400
/// rows and may spend 0.2 s on them (a preempted writer is not a slow one;
/// one whose encoding takes more than half its time is, and then the flush
/// period at most doubles).
fn live_budget_ns(since_last_flush_ns: u64, flush_ns: u64) -> u64 {
    since_last_flush_ns.max(flush_ns) / 2
}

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
    /// Names of the live histograms, in attach order.
    names: Vec<String>,
    /// Whole-run copies (for the snapshot's percentiles).
    cums: Vec<LatencyHistogram>,
    /// The stats intervals since the last `.hlog` interval, merged.
    acc: Vec<LatencyHistogram>,
    hlog: Option<rt::HlogWriter>,
    stats: Option<Box<dyn StatsSink>>,
    rec: Option<Recorder>,
    taps: Vec<TapRx>,
    frames: Option<Frames>,
    /// When `drain_rows` last ran (the live frames' budget is half the time since).
    last_drain_ns: Option<u64>,
    tid: u64,
    t0: u64,
    /// Start of the pending `.hlog` interval and of the last stats interval.
    hlog_from_t_s: f64,
    stats_from_t_s: f64,
    cycles_at_last_stats: u64,
    end: WriterEnd,
    rt_faults0: Option<u64>,
    snapshots: u64,
}

fn writer_main(
    mut spec: WriterSpec,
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
    let hists = live.hist_names();
    let make = || {
        hists
            .iter()
            .filter_map(|(n, max)| new_hist(n, *max).ok())
            .collect()
    };
    let factory = spec.stats.take();
    let (rec, taps) = (spec.recording.take(), std::mem::take(&mut spec.taps));
    let frame_spec = spec.frames.take();
    let mut run = Run {
        spec: &spec,
        live,
        rows,
        names: hists.iter().map(|(n, _)| n.clone()).collect(),
        cums: make(),
        acc: make(),
        hlog: None,
        stats: None,
        rec,
        taps,
        frames: None,
        last_drain_ns: None,
        tid: 0,
        t0: 0,
        hlog_from_t_s: 0.0,
        stats_from_t_s: 0.0,
        cycles_at_last_stats: 0,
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
    if let Some(f) = frame_spec {
        match (f.open)() {
            Ok(sink) => {
                let (role, inc) = (spec.role, spec.incarnation);
                run.frames = Some(Frames::new(sink, role, inc, f.mode, &f.config_toml));
            }
            Err(e) => run.error(format!("live frames not published: {e}")),
        }
    }
    if let Some(f) = factory {
        match f() {
            Ok(sink) => run.stats = Some(sink),
            Err(e) => run.error(format!("interval statistics not published: {e}")),
        }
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
        let stats_ns = secs_ns(spec.stats_interval_s);
        // The `.hlog` interval: a whole number of stats intervals.
        let per_live = (spec.live_interval_s / spec.stats_interval_s.max(1e-6))
            .round()
            .max(1.0) as u64;
        let (mut next_flush, mut next_stats) = (run.t0, run.t0.saturating_add(stats_ns));
        let mut k = 0u64;
        loop {
            park_until(next_flush.min(next_stats), shared);
            if shared.done.load(Ordering::Acquire) {
                break;
            }
            let now = rt::now_ns();
            if now >= next_flush {
                run.drain_rows();
                next_flush = now.saturating_add(flush_ns);
            }
            if now >= next_stats {
                let t_s = now.saturating_sub(run.t0) as f64 * 1e-9;
                if run.interval() {
                    k += 1;
                    if k.is_multiple_of(per_live) {
                        run.write_hlog(t_s);
                        run.snapshot(t_s, false);
                    }
                }
                next_stats = next_stats.saturating_add(stats_ns).max(now);
            }
        }
        // The loop has closed its live side and pushes no more rows.
        run.drain_rows();
        let now = rt::now_ns();
        let t_s = now.saturating_sub(run.t0) as f64 * 1e-9;
        run.last_interval();
        run.write_hlog(t_s);
        run.snapshot(t_s, true);
        if let Some(w) = run.hlog.as_mut()
            && let Err(e) = w.flush()
        {
            let msg = e.to_string();
            run.error(msg);
        }
    }
    run.end.viewer_frames = run.frames.as_ref().and_then(Frames::account);
    if let Some(r) = &run.rows {
        let (w, d) = r.counts();
        run.end.rows_written = w;
        run.end.rows_dropped = d;
        run.end.ring_capacity = r.capacity();
    }
    run.finish_recording();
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

    /// Ends the recording with what it holds and whether anything was lost.
    fn finish_recording(&mut self) {
        let Some(rec) = self.rec.take() else {
            return;
        };
        let samples_dropped: u64 = self.taps.iter().map(|t| t.events.dropped()).sum();
        let rows_dropped = self.end.rows_dropped;
        let complete = samples_dropped == 0 && rows_dropped == 0;
        let path = rec.path().to_path_buf();
        let fields = [
            ("samples_dropped", samples_dropped.to_string()),
            ("rows_dropped", rows_dropped.to_string()),
            ("complete", complete.to_string()),
        ];
        match rec.finish(&fields) {
            Ok(messages) => {
                self.end.recording = Some(RecordingEnd {
                    path,
                    messages,
                    samples_dropped,
                    complete,
                })
            }
            Err(e) => self.error(format!("recording stopped: {e}")),
        }
    }

    fn drain_rows(&mut self) {
        let now = rt::now_ns();
        let since = now.saturating_sub(self.last_drain_ns.replace(now).unwrap_or(now));
        let budget_ns = live_budget_ns(since, secs_ns(self.spec.flush_interval_s));
        if let Some(f) = self.frames.as_mut() {
            f.refresh(now, budget_ns);
        }
        let live = self.frames.as_mut().filter(|f| f.wanted());
        if let Some(r) = self.rows.as_mut()
            && let Err(e) = r.drain(self.rec.as_mut(), live)
        {
            let msg = e.to_string();
            self.error(msg);
        }
        // The taps after the rows: every sample a drained row's step used
        // was pushed before that row, so it is written in the same chunk or
        // an earlier one, and a recording cut by a crash never holds a row
        // without its inputs.
        // Drained whether or not anyone wants them, so a full tap means a
        // slow writer, never an idle one.
        let mut live = self.frames.as_mut().filter(|f| f.wanted());
        let mut rec = self.rec.as_mut();
        for t in self.taps.iter_mut() {
            let (hop, end) = (t.hop, t.end);
            t.events.drain(|ev| {
                Frames::sample(live.as_deref_mut(), rec.as_deref_mut(), hop, end, ev);
            });
        }
        if let Some(rec) = rec {
            rec.maybe_close_chunk(rt::now_ns());
        }
    }

    /// One stats interval: the halves the loop left, summarised for the
    /// stats sample and merged into the pending `.hlog` interval.
    fn interval(&mut self) -> bool {
        let mut sums: Vec<(String, stats::Summary)> = Vec::with_capacity(self.acc.len());
        let (names, acc) = (&self.names, &mut self.acc);
        // Summarise and merge under the flip (the reader resets the half after).
        let took = self.live.take_interval(500_000_000, &mut |id, h| {
            if let (Some(n), Some(a)) = (names.get(id), acc.get_mut(id)) {
                sums.push((n.clone(), stats::Summary::of(h)));
                a.merge(h);
            }
        });
        if took {
            self.publish_stats(&sums, false);
        }
        took
    }

    fn last_interval(&mut self) {
        let mut sums: Vec<(String, stats::Summary)> = Vec::with_capacity(self.acc.len());
        let (names, acc) = (&self.names, &mut self.acc);
        self.live.take_last(&mut |id, h| {
            if let (Some(n), Some(a)) = (names.get(id), acc.get_mut(id)) {
                sums.push((n.clone(), stats::Summary::of(h)));
                a.merge(h);
            }
        });
        self.publish_stats(&sums, true);
    }

    fn publish_stats(&mut self, sums: &[(String, stats::Summary)], last: bool) {
        let probes = match self.rows.as_mut() {
            Some(r) => r.take_probes(),
            None => [ProbeStat::empty(""); 4],
        };
        // The clock is read next to the cycle counter, not where the flip
        // began: this thread is not real-time and may have been preempted
        // in between, which would skew the interval's rate.
        let now_ns = rt::now_ns();
        let t_s = now_ns.saturating_sub(self.t0) as f64 * 1e-9;
        let cycles = self.live.counters.cycles();
        if self.stats.is_none() && self.rec.is_none() && self.frames.is_none() {
            self.cycles_at_last_stats = cycles;
            self.stats_from_t_s = t_s;
            return;
        }
        let input = stats::StatsInput {
            role: self.spec.role,
            incarnation: self.spec.incarnation,
            t_ns: now_ns,
            run_t_s: t_s,
            interval_s: (t_s - self.stats_from_t_s).max(0.0),
            cycles_in_interval: cycles.saturating_sub(self.cycles_at_last_stats),
            counters: self.live.counters.load(),
            hists: stats::IntervalHists::of(self.spec.role, sums),
            probes,
            rows: self.rows.as_ref().map_or((0, 0), |r| r.counts()),
            rss_kib: rt::proc_stats::rss_kib(),
            last,
        };
        let sample = stats::build(&input);
        if let Some(sink) = self.stats.as_mut() {
            sink.publish(&sample);
        }
        if let Some(rec) = self.rec.as_mut() {
            rec.stats(&sample);
        }
        if let Some(f) = self.frames.as_mut() {
            f.stats(&sample);
        }
        self.cycles_at_last_stats = cycles;
        self.stats_from_t_s = t_s;
    }

    /// Appends the pending interval to the `.hlog` and folds it into the
    /// whole-run copies.
    fn write_hlog(&mut self, t_s: f64) {
        let from = self.hlog_from_t_s.max(0.0);
        let dur = (t_s - from).max(0.0);
        let mut errs = Vec::new();
        for (a, c) in self.acc.iter_mut().zip(self.cums.iter_mut()) {
            if let Some(w) = self.hlog.as_mut()
                && let Err(e) = w.write_interval(a, from, dur, Some(a.name()))
            {
                errs.push(e.to_string());
            }
            c.merge(a);
            a.reset();
        }
        for e in errs {
            self.error(e);
        }
        if let Some(w) = self.hlog.as_mut() {
            let _ = w.flush();
        }
        self.hlog_from_t_s = t_s;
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
        let (rows_written, rows_dropped) = self.rows.as_ref().map_or((0, 0), |r| r.counts());
        let snap = Snapshot {
            role: self.spec.role,
            pid: std::process::id(),
            incarnation: self.spec.incarnation,
            last,
            t_s,
            intervals: l.intervals,
            counters: self.live.counters.load(),
            rows_written,
            rows_dropped,
            rss_kib: rss,
            rss_kib_start: l.rss_kib_start,
            rss_kib_max: l.rss_kib_max,
            rt_minor_faults: l.rt_minor_faults,
            hists_us: self
                .cums
                .iter()
                .map(|c| (c.name().to_string(), c.summary_us()))
                .collect(),
        };
        let path = snapshot_path(&self.spec.dir, self.spec.role);
        if let Err(e) = snap.write(&path) {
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
    use telemetry::hist::MAX_LATENCY_NS;
    use telemetry::live::Hist;
    use telemetry::live::live;
    use telemetry::ring::ring;

    #[derive(Debug, Clone, Copy, Default, serde::Serialize, serde::Deserialize, PartialEq)]
    struct Row {
        t_s: f64,
    }

    impl teleop::Probes for Row {
        const PROBES: [&'static str; 4] = ["t_s", "", "", ""];
        fn probe_values(&self) -> [f64; 4] {
            [self.t_s, 0.0, 0.0, 0.0]
        }
    }

    #[test]
    fn a_preempted_writer_may_catch_up_its_live_rows() {
        let flush = 50_000_000;
        // On time: half a flush interval.
        assert_eq!(live_budget_ns(flush, flush), 25_000_000);
        assert_eq!(live_budget_ns(1_000, flush), 25_000_000);
        // Held off the CPU for 0.4 s: 0.2 s for the 400 rows it finds.
        assert_eq!(live_budget_ns(400_000_000, flush), 200_000_000);
    }

    /// Keeps what it is given.
    struct Collect(std::sync::Arc<std::sync::Mutex<Vec<protocol::StatsSample>>>);

    impl StatsSink for Collect {
        fn publish(&mut self, s: &protocol::StatsSample) {
            if let Ok(mut v) = self.0.lock() {
                v.push(*s);
            }
        }
    }

    #[test]
    fn streams_rows_and_intervals_while_the_loop_runs() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().to_path_buf();
        let mut h = Hist::new("master_wakeup_latency", MAX_LATENCY_NS).unwrap();
        let (side, reader) = live(&mut [&mut h], protocol::Counters::default()).unwrap();
        let published = std::sync::Arc::new(std::sync::Mutex::new(Vec::new()));
        let sink = Collect(published.clone());
        // Room for every row of the 120 ms run (at most 240): a loaded
        // machine may delay the writer, never make it drop here.
        let (mut tx, rx) = ring::<telemetry::tap::StepRow<Row>>(1024);
        let csv = result_path(&dir, Role::Master, 0, "csv");
        let rows = CsvRows::open(rx, csv.clone()).unwrap();
        // A recording of the rows, the stats and one tapped hop.
        let mcap = dir.join("master-0.mcap");
        let recorder = recording::Recorder::create(
            &mcap,
            recording::RecordingMeta {
                role: Role::Master,
                incarnation: 0,
                mode: ptdpc::PcMode::Ptdpc,
                namespace: "test".into(),
                config_toml: "name = \"test\"\n".into(),
            },
        )
        .unwrap();
        let (mut sent, tap) = telemetry::tap::tap(
            protocol::Hop::MasterToShim,
            telemetry::tap::TapEnd::Sent,
            1024,
        );
        let spec = WriterSpec {
            role: Role::Master,
            incarnation: 0,
            dir: dir.clone(),
            flush_interval_s: 0.005,
            stats_interval_s: 0.01,
            live_interval_s: 0.02,
            stats: Some(Box::new(move || Ok(Box::new(sink) as Box<dyn StatsSink>))),
            recording: Some(recorder),
            taps: vec![tap],
            frames: None,
            rt: RtRequest::default(),
        };
        let w = Writer::start(spec, reader, Some(Box::new(rows))).unwrap();
        w.started(rt::now_ns());
        let mut n = 0u64;
        let until = rt::now_ns() + 120_000_000;
        let mut flushed_mid_run = false;
        while rt::now_ns() < until {
            n += 1;
            tx.push(telemetry::tap::StepRow {
                wake_ns: 1_000 + n,
                index: n - 1,
                row: Row { t_s: n as f64 },
            });
            sent.push(telemetry::tap::SampleEvent {
                t_ns: 1_000 + n,
                accepted: true,
                sample: protocol::AnySample::Command(protocol::CommandSample {
                    seq: n,
                    ..Default::default()
                }),
            });
            h.record(1000);
            side.counters.store(&protocol::Counters {
                cycles: n,
                ..Default::default()
            });
            side.tick();
            std::thread::sleep(Duration::from_micros(500));
            if n == 60 {
                // Rows reach the file while the loop runs, not at its end:
                // the loop is still open while we wait for them (up to 10 s,
                // the writer is an ordinary thread on a loaded machine).
                let waited = std::time::Instant::now();
                while !flushed_mid_run && waited.elapsed() < Duration::from_secs(10) {
                    let got = results::csv::read_rows::<Row, Row>(&csv).unwrap();
                    flushed_mid_run = got.rows.len() >= 40;
                    std::thread::sleep(Duration::from_millis(1));
                }
            }
        }
        side.close();
        let end = w.finish();
        assert!(flushed_mid_run);
        assert!(end.errors.is_empty(), "{:?}", end.errors);
        assert_eq!(end.rows_written + end.rows_dropped, n);
        let got = results::csv::read_rows::<Row, Row>(&csv).unwrap();
        assert_eq!(got.rows.len() as u64, end.rows_written);
        assert!(end.live.intervals >= 3, "{:?}", end.live);
        let snap: serde_json::Value =
            results::files::read_json(&snapshot_path(&dir, Role::Master)).unwrap();
        assert_eq!(snap["final"], true);
        assert_eq!(snap["counters"]["cycles"], n);
        assert_eq!(snap["hists_us"]["master_wakeup_latency"]["count"], n);
        let hlog = std::fs::read_to_string(result_path(&dir, Role::Master, 0, "hlog")).unwrap();
        let intervals = hlog
            .lines()
            .filter(|l| l.starts_with("Tag=master_wakeup_latency,"))
            .count();
        assert_eq!(intervals as u64, end.live.intervals);
        // Interval statistics: at least one per `.hlog` interval, the last
        // marked final with every cycle counted.
        let stats = published.lock().unwrap().clone();
        assert!(stats.len() as u64 >= end.live.intervals, "{}", stats.len());
        let last = stats.last().unwrap();
        assert_eq!(
            last.flags & protocol::stats_flags::FINAL,
            protocol::stats_flags::FINAL
        );
        assert_eq!(last.cycles, n);
        assert_eq!(protocol::unpack_name(last.probe0_name), "t_s");
        // The recording holds every row (with its step and wake time),
        // every sample, every published interval and the config.
        let r = end.recording.clone().unwrap();
        assert!(r.complete && r.samples_dropped == 0, "{r:?}");
        let got = recording::read(&mcap).unwrap();
        assert_eq!(got.damage, None);
        let rows: Vec<serde_json::Value> = got
            .on_topic("/ptdpc/master/rows")
            .map(|(_, m)| serde_json::from_slice(&m.data).unwrap())
            .collect();
        assert_eq!(rows.len() as u64, end.rows_written);
        assert_eq!(rows[4]["t_s"], 5.0);
        assert_eq!(
            (rows[4]["step"].as_u64(), rows[4]["wake_ns"].as_u64()),
            (Some(4), Some(1_005))
        );
        assert_eq!(got.on_topic("/ptdpc/master_to_shim/sent").count() as u64, n);
        assert_eq!(got.on_topic("/ptdpc/master/stats").count(), stats.len());
        assert_eq!(
            got.attachment("config.toml").map(|a| a.data.clone()),
            Some(b"name = \"test\"\n".to_vec())
        );
        let end_meta = got.metadata_named("telepass.end").next().unwrap();
        assert_eq!(end_meta["complete"], "true");
        assert_eq!(r.messages, got.messages.len() as u64);
        let mid = &stats[stats.len() / 2];
        assert!(
            mid.rate_hz > 100.0 && mid.wake_p50_us > 0.9 && mid.wake_p50_us < 1.1,
            "{mid:?}"
        );
        assert!(mid.probe0_min <= mid.probe0_last && mid.probe0_last <= mid.probe0_max);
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
