//! `telepass bridge`: carries one namespace's iceoryx2 services between two
//! hosts, so a master on host A and a slave on host B (with the shim on
//! either side, or none) exchange the same `#[repr(C)]` samples they
//! exchange through shared memory on one host.
//!
//! The transport is iceoryx2's own link (`iceoryx2-link`: discovery,
//! bridges) over its tunnel backend (`iceoryx2-link-tunnel`) and Zenoh
//! carrier (`iceoryx2-integrations-zenoh-link-carrier`): a local service is
//! exported, relayed as the bytes it holds, and mirrored on the far host,
//! where the real-time processes open it as they would any other. The
//! frames of publish-subscribe services cross on a data path of the
//! bridge's own (`crossing`, `datapath`), off the link's `&mut` loop, so a
//! discovery never holds them.
//! Nothing here runs inside a real-time loop, and the processes are
//! unchanged: the bridge is one more iceoryx2 node of the namespace.
//!
//! - [`endpoint`]: the `--listen`/`--connect` endpoints, checked before
//!   anything opens.
//! - [`zconfig`]: the Zenoh configuration: explicit endpoints only (no
//!   scouting), mutual TLS when certificates are configured.
//! - [`log`]: iceoryx2's warnings as one-line bridge messages, a peer's
//!   differing sample types as a plain type error.
//! - [`spec`]: what one bridge carries and the checks of its arguments.
//! - `run` (feature `link`, on by default): the process: its three threads
//!   (Zenoh's receive thread publishing inbound frames, the data path
//!   sending local samples when a publisher wakes it, discovery off the
//!   data path), status lines, stop on a signal; `crossing`, `datapath`,
//!   `discovery`, `carrier`, `wake`, `changes` and `status` are its pieces.
//!   Without the feature the crate keeps its argument checks and [`run()`]
//!   says how to get a build that carries: the Zenoh family is a third of a
//!   cold build, and a user who only simulates should not pay for it.
//!
//! What only the namespace's services cross: the bridge's node lives under
//! the namespace's iceoryx2 `global.prefix` (it sees no other namespace) and
//! its link admits only names starting with `{namespace}/`.

/// A line on stdout that never panics: a reader that went away (a closed
/// pipe) must not take the bridge down with it.
#[cfg(feature = "link")]
macro_rules! say {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let mut out = std::io::stdout().lock();
        let _ = writeln!(out, $($arg)*);
        let _ = out.flush();
    }};
}

#[cfg(feature = "link")]
mod backlog;
#[cfg(feature = "link")]
mod carrier;
#[cfg(feature = "link")]
mod changes;
#[cfg(feature = "link")]
mod crossing;
#[cfg(feature = "link")]
mod datapath;
#[cfg(feature = "link")]
mod discovery;
pub mod endpoint;
#[cfg(feature = "link")]
pub mod log;
#[cfg(feature = "link")]
pub mod run;
pub mod spec;
#[cfg(feature = "link")]
mod status;
#[cfg(feature = "link")]
mod wake;
#[cfg(feature = "link")]
pub mod zconfig;

mod error;

#[cfg(feature = "link")]
pub use crossing::{FrameQos, frame_key, frame_qos, frame_stamp};
pub use endpoint::{Endpoint, Scheme};
pub use error::BridgeError;
#[cfg(feature = "link")]
pub use run::run;
pub use spec::{BridgeSpec, TlsFiles, required_services};
/// The Zenoh the bridge runs on (`benches/bridge_latency.rs` measures it
/// alone, with the same configuration).
#[cfg(feature = "link")]
pub use zenoh;

/// Whether this build carries services (the `link` feature).
pub const CARRIES: bool = cfg!(feature = "link");

/// Without the `link` feature nothing can be carried: say so and how to get
/// a build that can, before anything opens.
#[cfg(not(feature = "link"))]
pub fn run(spec: &BridgeSpec) -> Result<(), BridgeError> {
    spec.check()?;
    Err(BridgeError::NotBuilt)
}
