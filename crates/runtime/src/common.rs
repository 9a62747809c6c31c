//! Set-up and bookkeeping shared by the three process loops.

use std::path::Path;
use std::time::{Duration, SystemTime};

use config::Experiment;
use iceoryx2::prelude::{Node, ipc};
use protocol::{Role, make_node};
use rt::{LatencyHistogram, RtRequest};

use crate::result::RtRecord;
use crate::{ProcessOpts, RuntimeError, role_name, signals};

/// Most rows a process keeps: 4 M master rows are ≈ 384 MB (96 B each),
/// a little over one hour at 1 kHz. Rows beyond are counted, not kept.
pub const ROW_CAP: usize = 4_000_000;

/// Iceoryx2 node and the start-up facts every process reports.
pub(crate) struct Setup {
    pub node: Node<ipc::Service>,
    pub cleaned: usize,
}

/// Signal handler, result folder, stale-resource cleanup, node.
pub(crate) fn begin(role: Role, opts: &ProcessOpts) -> Result<Setup, RuntimeError> {
    for sig in signals::install() {
        eprintln!(
            "{}: warning: could not install a {sig} handler",
            role_name(role)
        );
    }
    std::fs::create_dir_all(&opts.result_dir).map_err(|e| RuntimeError::io(&opts.result_dir, e))?;
    // A peer (or this role's previous incarnation) may have crashed and left
    // its node and ports behind; remove them before opening the services.
    let report = protocol::cleanup_dead_nodes(&opts.namespace)?;
    if report.failed > 0 {
        eprintln!(
            "{}: warning: {} dead iceoryx2 node(s) could not be cleaned up",
            role_name(role),
            report.failed
        );
    }
    let name = format!("{}_{}", role_name(role), std::process::id());
    let node = make_node(&opts.namespace, &name)?;
    Ok(Setup {
        node,
        cleaned: report.cleaned,
    })
}

/// Applies the config's pinning, priority and memory locking to the calling
/// thread; warns once on stderr for each thing the kernel refused.
pub(crate) fn apply_rt(role: Role, exp: &Experiment) -> RtRecord {
    let r = &exp.realtime;
    let (core, priority) = match role {
        Role::Master => (r.master_core, r.master_priority),
        Role::Slave => (r.slave_core, r.slave_priority),
        Role::Shim | Role::Supervisor => (r.shim_core, r.shim_priority),
    };
    let req = RtRequest {
        core,
        priority: Some(priority),
        mlockall: r.mlockall,
        prefault_stack_kib: r.prefault_stack_kib,
    };
    let got = rt::apply(&req);
    for what in &got.not_applied {
        eprintln!("{}: warning: not applied: {what}", role_name(role));
    }
    RtRecord {
        requested_core: core,
        requested_priority: Some(priority),
        requested_mlockall: r.mlockall,
        policy: got.policy,
        priority: got.priority,
        core: got.core,
        mlockall: got.mlockall,
        stack_prefaulted_kib: got.stack_prefaulted_kib,
        not_applied: got.not_applied,
    }
}

pub(crate) fn overrun_policy(exp: &Experiment) -> rt::OverrunPolicy {
    match exp.realtime.overrun_policy {
        config::OverrunPolicy::Skip => rt::OverrunPolicy::Skip,
        config::OverrunPolicy::CatchUp => rt::OverrunPolicy::CatchUp,
    }
}

/// The loop period in whole ns, rounded as the simulator rounds it.
pub fn period_ns(hz: f64) -> Result<u64, RuntimeError> {
    let p = (1e9 / hz).round();
    if p.is_finite() && p >= 1.0 {
        Ok(p as u64)
    } else {
        Err(RuntimeError::Rate { hz })
    }
}

/// Telemetry rows in storage allocated and written before the loop, so
/// storing a row neither allocates nor faults a page.
pub(crate) struct RowBuf<R> {
    rows: Vec<R>,
    n: usize,
    pub dropped: u64,
}

impl<R: Copy + Default> RowBuf<R> {
    /// Room for `cap` rows (at most [`ROW_CAP`]), every page touched now.
    pub fn new(cap: usize) -> Self {
        let cap = cap.min(ROW_CAP);
        let mut rows = Vec::with_capacity(cap);
        rows.resize(cap, R::default());
        Self {
            rows,
            n: 0,
            dropped: 0,
        }
    }

    #[inline]
    pub fn push(&mut self, r: R) {
        if let Some(slot) = self.rows.get_mut(self.n) {
            *slot = r;
            self.n += 1;
        } else {
            self.dropped += 1;
        }
    }

    pub fn into_rows(mut self) -> Vec<R> {
        self.rows.truncate(self.n);
        self.rows
    }
}

/// Rows to pre-allocate for `duration_s` at `hz` (plus slack for rounding).
pub(crate) fn row_capacity(duration_s: f64, hz: f64, keep: bool) -> usize {
    if !keep {
        return 0;
    }
    let n = (duration_s.max(0.0) * hz).ceil();
    if n.is_finite() {
        (n as usize).saturating_add(2)
    } else {
        ROW_CAP
    }
}

/// Allocation and page-fault accounting of the steady state: from the first
/// cycle after warm-up to the end of the loop.
pub(crate) struct Steady {
    warmup: u64,
    started: bool,
    cycles: u64,
    allocs0: u64,
    faults0: Option<u64>,
    system0: Option<u64>,
    ipc_allocs: u64,
    ipc_allocs0: u64,
}

fn system_allocs(alloc: Option<&'static rtalloc::RtAlloc>) -> Option<u64> {
    alloc.map(|a| a.stats().fallbacks())
}

fn thread_minor_faults() -> Option<u64> {
    rt::proc_stats::thread_faults().map(|f| f.minor)
}

/// Steady-state counts: (cycles, our allocs, iceoryx2 allocs, system allocs, minor faults).
pub(crate) type SteadyCounts = (u64, u64, u64, Option<u64>, Option<u64>);

impl Steady {
    pub fn new(warmup_cycles: u64) -> Self {
        Self {
            warmup: warmup_cycles,
            started: false,
            cycles: 0,
            allocs0: 0,
            faults0: None,
            system0: None,
            ipc_allocs: 0,
            ipc_allocs0: 0,
        }
    }

    /// Call at the top of every cycle, `cycle` counting from 0.
    #[inline]
    pub fn on_cycle(&mut self, cycle: u64, alloc: Option<&'static rtalloc::RtAlloc>) {
        if self.started {
            self.cycles += 1;
        } else if cycle >= self.warmup {
            // One getrusage, once: the window opens.
            self.started = true;
            self.cycles = 1;
            self.faults0 = thread_minor_faults();
            self.system0 = system_allocs(alloc);
            self.ipc_allocs0 = self.ipc_allocs;
            self.allocs0 = rtalloc::thread_allocs();
        }
    }

    /// Runs an iceoryx2 publish, booking its allocations separately from ours.
    #[inline]
    pub fn ipc<T>(&mut self, f: impl FnOnce() -> T) -> T {
        let a = rtalloc::thread_allocs();
        let r = f();
        self.ipc_allocs += rtalloc::thread_allocs().wrapping_sub(a);
        r
    }

    pub fn finish(&self, alloc: Option<&'static rtalloc::RtAlloc>) -> SteadyCounts {
        if !self.started {
            return (0, 0, 0, None, None);
        }
        let total = rtalloc::thread_allocs().wrapping_sub(self.allocs0);
        let ipc = self.ipc_allocs - self.ipc_allocs0;
        let faults = thread_minor_faults()
            .zip(self.faults0)
            .map(|(b, a)| b.saturating_sub(a));
        let system = system_allocs(alloc)
            .zip(self.system0)
            .map(|(b, a)| b.saturating_sub(a));
        (self.cycles, total.saturating_sub(ipc), ipc, system, faults)
    }
}

/// Wall-clock time of the CLOCK_MONOTONIC instant `start_at_ns`.
pub(crate) fn wall_time_of(start_at_ns: u64) -> SystemTime {
    let now_mono = rt::now_ns();
    let now = SystemTime::now();
    if start_at_ns >= now_mono {
        now + Duration::from_nanos(start_at_ns - now_mono)
    } else {
        now - Duration::from_nanos(now_mono - start_at_ns)
    }
}

pub(crate) fn unix_s(t: SystemTime) -> f64 {
    t.duration_since(SystemTime::UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64())
}

/// One `.hlog` with one interval per histogram (the whole run), tagged with
/// the histogram's name.
pub(crate) fn write_hlog(
    path: &Path,
    start: SystemTime,
    run_s: f64,
    hists: &[&LatencyHistogram],
) -> Result<(), RuntimeError> {
    let mut w = rt::HlogWriter::new(path, start)?;
    for h in hists {
        w.write_interval(h, 0.0, run_s.max(0.0), Some(h.name()))?;
    }
    w.flush()?;
    Ok(())
}

/// Writes rows as CSV with the simulator's header (`report` crate).
pub(crate) fn write_rows<R: serde::Serialize + Default>(
    path: &Path,
    rows: &[R],
) -> Result<(), RuntimeError> {
    let mut sink = report::CsvSink::<R>::open(path)?;
    for r in rows {
        sink.push(r)?;
    }
    sink.finish()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn period_matches_the_simulator() {
        assert_eq!(period_ns(1000.0).unwrap(), 1_000_000);
        assert_eq!(period_ns(5.0).unwrap(), 200_000_000);
        assert!(period_ns(0.0).is_err());
        assert!(period_ns(f64::NAN).is_err());
        assert!(period_ns(1e12).is_err());
    }

    #[test]
    fn row_sizes_match_the_documented_memory_cost() {
        // README: 96 B per master row, 112 B per slave row.
        assert_eq!(size_of::<teleop::MasterRow>(), 96);
        assert_eq!(size_of::<teleop::SlaveRow>(), 112);
    }

    #[test]
    fn row_buf_keeps_up_to_capacity() {
        let mut b = RowBuf::<u32>::new(3);
        for v in 1..=5 {
            b.push(v);
        }
        assert_eq!(b.dropped, 2);
        assert_eq!(b.into_rows(), vec![1, 2, 3]);
        assert_eq!(row_capacity(3.0, 1000.0, true), 3002);
        assert_eq!(row_capacity(3.0, 1000.0, false), 0);
    }
}
