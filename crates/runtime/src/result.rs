//! The result file each process writes at the end of its run
//! (`<role>-<incarnation>.json`), read back by the supervisor.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::RuntimeError;
use crate::stats::{HistDump, HopRx, HopTx, LoopTiming};

/// What real-time settings were asked for and what the kernel gave.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct RtRecord {
    pub requested_core: Option<usize>,
    pub requested_priority: Option<u8>,
    pub requested_mlockall: bool,
    pub policy: String,
    pub priority: Option<u8>,
    pub core: Option<usize>,
    pub mlockall: bool,
    pub stack_prefaulted_kib: usize,
    pub not_applied: Vec<String>,
}

/// One direction of the shim's link.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct LinkRecord {
    pub sent: u64,
    pub pushed: u64,
    pub delivered: u64,
    pub overflow: u64,
    pub dropped_late: u64,
    pub superseded: u64,
    pub in_flight: u64,
    pub lost_by_model: u64,
}

impl From<link::LinkStats> for LinkRecord {
    fn from(s: link::LinkStats) -> Self {
        Self {
            sent: s.sent(),
            pushed: s.pushed,
            delivered: s.delivered,
            overflow: s.overflow,
            dropped_late: s.dropped_late,
            superseded: s.superseded,
            in_flight: s.in_flight,
            lost_by_model: s.lost_by_model,
        }
    }
}

impl LinkRecord {
    pub fn add(&mut self, o: &LinkRecord) {
        self.sent += o.sent;
        self.pushed += o.pushed;
        self.delivered += o.delivered;
        self.overflow += o.overflow;
        self.dropped_late += o.dropped_late;
        self.superseded += o.superseded;
        self.in_flight += o.in_flight;
        self.lost_by_model += o.lost_by_model;
    }
}

/// Shim-only results.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ShimRecord {
    pub forward: LinkRecord,
    pub backward: LinkRecord,
    /// Applied delay (shim tx − sender's send time) − the delay the model asked for.
    pub delay_error_forward: HistDump,
    pub delay_error_backward: HistDump,
    /// Shim tx − the release time the delay line scheduled (both directions):
    /// how late the shim itself was.
    pub release_lateness: HistDump,
}

/// Everything one process measured.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ProcessResult {
    pub role: String,
    pub pid: u32,
    pub incarnation: u32,
    pub run_id: u64,
    pub pc: String,
    pub namespace: String,
    /// The common timeline: CLOCK_MONOTONIC origin and length of the run.
    pub start_at_ns: u64,
    pub duration_ns: u64,
    /// Run time (s since start_at) of this process's first step; > 0 when it
    /// joined a run in progress (after a restart).
    pub joined_at_s: f64,
    pub last_step_t_s: f64,
    /// "duration", "signal" or "control".
    pub stopped_by: String,
    /// Dead nodes whose iceoryx2 resources this process removed at start.
    pub cleaned_dead_nodes: usize,
    pub realtime: RtRecord,
    pub loop_timing: LoopTiming,
    pub rx: Vec<HopRx>,
    pub tx: Vec<HopTx>,
    /// Sender's send time → this process's use of the sample (master:
    /// feedback; slave: command).
    pub e2e: Option<HistDump>,
    pub shim: Option<ShimRecord>,
    /// Steady state: the cycles after warm-up, to the end of the loop.
    pub steady_state_cycles: u64,
    /// Allocation events on the loop thread by our code (iceoryx2's loans excluded).
    pub steady_state_allocs: u64,
    /// Allocation events inside iceoryx2 publishes (one per loan), served by the pool.
    pub steady_state_ipc_allocs: u64,
    /// Allocations that reached the system allocator, whole process (None: allocator unknown).
    pub steady_state_system_allocs: Option<u64>,
    /// Minor page faults of the loop thread.
    pub steady_state_minor_faults: Option<u64>,
    /// Telemetry rows file next to this result, if written.
    pub rows_file: Option<String>,
    pub rows: u64,
    /// Rows not kept because the pre-allocated buffer was full.
    pub rows_dropped: u64,
    /// Times this side's watchdog went from fresh to tripped.
    pub watchdog_trips: u64,
    /// Wall-clock time of the run's start (s since the Unix epoch), for the `.hlog`.
    pub wall_start_unix_s: f64,
}

/// `<dir>/<role>-<incarnation>.<ext>`.
pub fn result_path(dir: &Path, role: &str, incarnation: u32, ext: &str) -> PathBuf {
    dir.join(format!("{role}-{incarnation}.{ext}"))
}

pub fn write_result(path: &Path, r: &ProcessResult) -> Result<(), RuntimeError> {
    let text = serde_json::to_string_pretty(r).map_err(|source| RuntimeError::Json {
        path: path.to_path_buf(),
        source,
    })?;
    std::fs::write(path, text + "\n").map_err(|e| RuntimeError::io(path, e))
}

pub fn read_result(path: &Path) -> Result<ProcessResult, RuntimeError> {
    let text = std::fs::read_to_string(path).map_err(|e| RuntimeError::io(path, e))?;
    serde_json::from_str(&text).map_err(|source| RuntimeError::Json {
        path: path.to_path_buf(),
        source,
    })
}
