//! What a process is told on its command line, beyond the experiment config.

use std::path::PathBuf;

use ptdpc::PcMode;

/// Options of one `telepass master|slave|shim` process.
#[derive(Debug, Clone)]
pub struct ProcessOpts {
    pub pc: PcMode,
    /// iceoryx2 namespace (service-name and shared-memory prefix).
    pub namespace: String,
    /// Only a start command with this run id is obeyed; `None` (by hand):
    /// any start command that is not already over.
    pub run_id: Option<u64>,
    /// Where `<role>-<incarnation>.{json,csv,hlog,seq.json}` are written.
    pub result_dir: PathBuf,
    /// 0 for the first start, +1 per restart by the supervisor.
    pub incarnation: u32,
    /// Without a supervisor: wait until the two peers are ready, then issue
    /// the start command (unless one is already there) and start.
    pub start_now: bool,
    /// Expected run length: sizes the sequence maps, and is the duration
    /// of a start command this process issues itself (`start_now`). The
    /// start command's duration decides when the loop stops.
    pub duration_s: f64,
    /// The process's global allocator, to count allocations that reached the
    /// system allocator in the steady state.
    pub alloc: Option<&'static rtalloc::RtAlloc>,
    /// Live statistics (interval `.hlog`, `<role>-snapshot.json`) every this
    /// many seconds; `None`: the config's `runtime.hlog_interval_s`.
    pub live_interval_s: Option<f64>,
    /// Record every sample sent and received, every row and the interval
    /// statistics into this MCAP file (implies the rows).
    pub record: Option<PathBuf>,
}

impl ProcessOpts {
    /// Defaults for a process run by hand in `namespace`.
    pub fn new(pc: PcMode, namespace: impl Into<String>, result_dir: impl Into<PathBuf>) -> Self {
        Self {
            pc,
            namespace: namespace.into(),
            run_id: None,
            result_dir: result_dir.into(),
            incarnation: 0,
            start_now: false,
            duration_s: 0.0,
            alloc: None,
            live_interval_s: None,
            record: None,
        }
    }
}
