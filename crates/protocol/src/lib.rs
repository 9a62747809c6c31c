//! The `#[repr(C)]` zero-copy sample types exchanged over iceoryx2, their
//! versioned type names, service names and validation.
//!
//! - [`samples`]: `CommandSample`, `FeedbackSample`, `StatusSample`,
//!   `ControlSample` and their wire enums/flags (layout in `LAYOUT.md`).
//! - [`services`]: service names and the [`Hop`] enum.
//! - [`validate`]: [`Validator`], [`Limits`], [`Reject`]: nothing invalid
//!   reaches an actuator.
//! - [`wire`]: the [`Wire`] trait the loops use for either data sample.
//! - [`ipc`]: per-namespace iceoryx2 config, nodes, ports, dead-node cleanup.
//! - [`access`]: the preflight that says whose iceoryx2 files are in the way
//!   (a machine shared by root and users) before any iceoryx2 call.
//! - [`cleanup`]: end-of-run removal of everything a namespace left behind,
//!   and [`TestNamespace`], the guard that makes a test clean up its namespace.
//! - [`catalog`]: a namespace's prefix, services and type names (`ns-info`).
//! - [`layout`]: field tables; [`layout_doc`]: the `LAYOUT.md` generator.
//! - [`frame`]: `TelemetryFrame`, the writer threads' JSON frames for live
//!   viewers.
//! - [`device`]: the device protocol (a wheel's and a vehicle's state,
//!   command and status services, their lifecycle and validation).
//! - [`counters`]: a process's live counters, typed, and their flat names
//!   in files.
//! - [`clock`]: which CLOCK_MONOTONIC a start command was issued on, and
//!   where its start falls on the receiver's.

pub mod access;
pub mod catalog;
pub mod cleanup;
pub mod clock;
pub mod counters;
pub mod device;
pub mod frame;
pub mod ipc;
pub mod layout;
pub mod layout_doc;
pub mod samples;
pub mod services;
pub mod validate;
pub mod wire;

pub use access::{AccessError, ROOT_ENV, SHM_DIR};
pub use cleanup::{
    NamespaceCleanup, TestNamespace, cleanup_namespace, listed_nodes, namespace_leftovers,
};
pub use counters::{CounterName, Counters, LinkCounts, PerHop, RxCounts, RxSlot};
pub use device::{
    DeviceKind, DeviceLimits, DeviceStatusSample, DeviceValidator, Lifecycle, VehicleCommandSample,
    VehicleStateSample, WheelCommandSample, WheelStateSample,
};
pub use frame::{FRAME_BYTES, FrameKind, TelemetryFrame, split_message};
pub use ipc::{
    CleanupReport, DATA_BUFFER, ProtocolError, PubSubService, ServiceQos, cleanup_dead_nodes,
    ipc_config, make_node, namespace_prefix, open_publisher, open_publisher_with_service,
    open_subscriber, preflight, publish, publisher_count,
};
pub use layout::{FieldDoc, WireLayout, json_schema};
pub use layout_doc::layout_markdown;
pub use samples::{
    CommandSample, ControlCommand, ControlSample, FeedbackSample, ProcState, Role, StatsSample,
    StatusSample, WirePcMode, pack_name, sample_flags, stats_flags, status_flags, unpack_name,
};
pub use services::{
    Direction, Hop, SERVICE_CONTROL, SERVICE_MASTER_TO_SHIM, SERVICE_MASTER_TO_SLAVE,
    SERVICE_SHIM_TO_MASTER, SERVICE_SHIM_TO_SLAVE, SERVICE_SLAVE_TO_MASTER, SERVICE_SLAVE_TO_SHIM,
    SERVICE_STATS, SERVICE_STATUS, SERVICE_TELEMETRY, hop_seq, service_name, stays_on_host,
};
pub use validate::{Limits, Reject, RejectCounts, Validator};
pub use wire::{AnySample, Wire};
