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
    /// Stream the telemetry rows to CSV (master and slave).
    pub write_rows: bool,
    /// Live statistics (interval `.hlog`, `<role>-snapshot.json`) every this
    /// many seconds; `None`: the config's `runtime.hlog_interval_s`.
    pub live_interval_s: Option<f64>,
    /// The deployment has a shim (`deploy.shim`): the sides publish and
    /// subscribe the hops through it; without one they meet on
    /// `command/master_to_slave` and `feedback/slave_to_master`, and the
    /// start handshake does not wait for a shim.
    pub with_shim: bool,
    /// Bridges the start handshake waits for (`deploy.bridged`: one per
    /// host, 2), each reporting `Ready` on `status` once it carries every
    /// hop of the deployment and has settled, so the run never starts on a
    /// half-open path nor into a bridge's discovery (`bridge_watch`).
    pub bridges: usize,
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
            write_rows: true,
            live_interval_s: None,
            with_shim: true,
            bridges: 0,
            record: None,
        }
    }
}
