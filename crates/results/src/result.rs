//! The result file each process writes at the end of its run
//! (`<role>-<incarnation>.json`), read back by the supervisor.

use protocol::Role;
use ptdpc::PcMode;
use serde::{Deserialize, Serialize};

use telemetry::hist::HistDump;
use telemetry::hops::{HopRx, HopTx};
use telemetry::loop_timing::LoopTiming;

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
    /// `/dev/cpu_dma_latency` held at this many µs for the run (as cyclictest does).
    #[serde(default)]
    pub cpu_dma_latency_us: Option<u32>,
    /// The writer thread's scheduling (telemetry rows, live statistics).
    #[serde(default)]
    pub writer: Option<WriterRt>,
    pub not_applied: Vec<String>,
}

/// What the writer thread asked for and got.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct WriterRt {
    pub requested_core: Option<usize>,
    /// 0: SCHED_OTHER.
    pub requested_priority: u8,
    pub policy: String,
    pub priority: Option<u8>,
    pub core: Option<usize>,
}

/// Why a loop ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum StopReason {
    /// The run's duration was over.
    #[default]
    Duration,
    /// SIGINT or SIGTERM.
    Signal,
    /// A stop command on `control`.
    Control,
}

names::names!(StopReason { Duration => "duration", Signal => "signal", Control => "control" }, serde);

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

/// The telemetry rows a process streamed to its CSV.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct RowsRecord {
    /// The CSV next to the result.
    pub file: String,
    /// Rows written.
    pub written: u64,
    /// Rows the loop could not hand over because the ring was full.
    pub dropped: u64,
    /// Ring capacity (rows) and the writer's flush interval: a crash loses
    /// at most what was in the ring and not yet flushed.
    pub ring_capacity: u64,
    pub flush_interval_s: f64,
}

/// Everything one process measured.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ProcessResult {
    pub role: Role,
    pub pid: u32,
    pub incarnation: u32,
    pub run_id: u64,
    pub pc: PcMode,
    pub namespace: String,
    /// The common timeline: CLOCK_MONOTONIC origin and length of the run.
    pub start_at_ns: u64,
    pub duration_ns: u64,
    /// Run time (s since start_at) of this process's first step; > 0 when it
    /// joined a run in progress (after a restart).
    pub joined_at_s: f64,
    pub last_step_t_s: f64,
    pub stopped_by: StopReason,
    /// Dead nodes whose iceoryx2 resources this process removed at start.
    pub cleaned_dead_nodes: usize,
    pub realtime: RtRecord,
    pub loop_timing: LoopTiming,
    pub rx: Vec<HopRx>,
    pub tx: Vec<HopTx>,
    /// Sender's send time → this process's use of the sample (master:
    /// feedback; slave: command).
    pub e2e: Option<HistDump>,
    /// Master: the round trip from the feedback's echo of its commands,
    /// on its own clock (forward + backward transit, the slave's hold removed).
    #[serde(default)]
    pub round_trip: Option<HistDump>,
    pub shim: Option<ShimRecord>,
    /// Steady state: the cycles after warm-up, to the end of the loop.
    pub steady_state_cycles: u64,
    /// Allocation events on the loop thread by our code (iceoryx2's loans excluded).
    pub steady_state_allocs: u64,
    /// Allocation events inside iceoryx2 publishes (one per loan), served by the pool.
    pub steady_state_ipc_allocs: u64,
    /// Allocations of the loop thread that reached the system allocator
    /// (None: the allocator is not `rtalloc`).
    pub steady_state_system_allocs: Option<u64>,
    /// Minor page faults of the loop thread.
    pub steady_state_minor_faults: Option<u64>,
    /// Telemetry rows streamed to CSV (sides only).
    pub rows: Option<RowsRecord>,
    /// Times this side's watchdog went from fresh to tripped.
    pub watchdog_trips: u64,
    /// Wall-clock time of the run's start (s since the Unix epoch), for the `.hlog`.
    pub wall_start_unix_s: f64,
    /// The process's recording (`--record`), if it made one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub recording: Option<RecordingEnd>,
    /// What the writer published for live viewers (`{ns}/telemetry`), if
    /// one ever subscribed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub viewer_frames: Option<ViewerFrames>,
    /// A side on `[hardware] ... = "device"`: what it received from its
    /// device and sent to it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub device: Option<DeviceRecord>,
    /// `telepass plant`: the simulated device's own account.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub plant: Option<PlantRecord>,
}

/// The writer's live frames for viewers: a row or sample is a message;
/// `shed` ones were past a flush's encoding budget (their seq skipped, so a
/// viewer counts them lost), `refused` frames found no iceoryx2 sample.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct ViewerFrames {
    pub messages: u64,
    pub frames: u64,
    pub shed: u64,
    pub refused: u64,
}

/// A side's account of its device (`{ns}/device/{kind}/...`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DeviceRecord {
    pub device: protocol::DeviceKind,
    /// State samples taken from the service.
    pub states_received: u64,
    pub states_accepted: u64,
    /// Of the received, rejected per reason (never used).
    pub rejected: telemetry::hops::Rejects,
    pub receive_errors: u64,
    pub commands_sent: u64,
    pub send_errors: u64,
    /// Steps without a valid state newer than `runtime.device_timeout_s`
    /// (the side's safe state), and how often it entered it.
    pub stale_steps: u64,
    pub stale_trips: u64,
    /// The driver's pids seen in its status, in order (a restart adds one).
    pub driver_pids: Vec<u32>,
    /// From the activation request to the device's `active` heartbeat.
    pub activation_s: f64,
}

/// A plant's account: commands it took and refused, its own watchdog, and
/// sensing → actuation (its state's stamp → the command computed from it
/// received), all on its own clock.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlantRecord {
    pub device: protocol::DeviceKind,
    pub states_sent: u64,
    pub commands_received: u64,
    pub commands_accepted: u64,
    pub rejected: telemetry::hops::Rejects,
    /// Lifecycle requests (`seq` 0) taken.
    pub requests: u64,
    /// Times its command watchdog put the hardware safe (no torque; hold, stop).
    pub watchdog_trips: u64,
    /// Cycles it spent safe while active.
    pub safe_cycles: u64,
    pub sense_to_actuate: HistDump,
    /// Cycles while active whose command was not the one answering the
    /// state it published the cycle before (none came, or two): the side
    /// and the device were out of lockstep for a step. The first such
    /// cycle's step index.
    #[serde(default)]
    pub out_of_step: u64,
    #[serde(default)]
    pub first_out_of_step: Option<u64>,
}

/// A finished recording.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct RecordingEnd {
    pub path: std::path::PathBuf,
    pub messages: u64,
    /// Samples the taps refused (ring full): the recording is incomplete.
    pub samples_dropped: u64,
    /// Whether every sample and row made it in.
    pub complete: bool,
}
