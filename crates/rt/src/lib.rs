//! Real-time plumbing: absolute-time periodic timer, overrun policy, SCHED_FIFO, pinning,
//! mlockall, RT environment checks, hdrhistogram recorders.
//!
//! Linux only: every module talks to Linux interfaces (`clock_nanosleep`, `sched_*`, `/proc`,
//! `/sys`). The crate holds no control science; it only gives the runtime's loops a steady clock,
//! the scheduling they asked for (or an honest record of what they did not get), and
//! allocation-free latency recording.

#[cfg(not(target_os = "linux"))]
compile_error!("the `rt` crate supports Linux only");

pub mod check;
pub mod clock;
mod error;
pub mod hist;
pub mod pm_qos;
pub mod proc_stats;
pub mod sched;
pub mod signals;
pub mod timer;

pub use check::{RtCheckItem, RtCheckReport, rt_check};
pub use clock::{Clock, ManualClock, Monotonic, now_ns, sleep_until_ns, thread_cpu_ns};
pub use error::RtError;
pub use hist::{HlogWriter, IntervalRecorder, LatencyHistogram, Percentiles, render_table};
pub use pm_qos::CpuDmaLatency;
pub use sched::{RtApplied, RtRequest, apply};
pub use timer::{OverrunPolicy, PeriodicTimer, Tick, Wake};
