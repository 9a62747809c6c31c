//! Errors of the bridge: each names what was given and what is wrong, on
//! one line.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum BridgeError {
    #[error("{flag} {value:?}: {reason}")]
    Endpoint {
        flag: &'static str,
        value: String,
        reason: String,
    },
    #[error("give at least one --listen or --connect endpoint")]
    NoEndpoint,
    #[error("{}: {reason}", path.display())]
    ZenohConfig { path: PathBuf, reason: String },
    #[error("zenoh config key {key}: {reason}")]
    ZenohKey { key: String, reason: String },
    #[error("cannot open the zenoh session: {0}")]
    Session(String),
    #[error("cannot create the iceoryx2 link: {0}")]
    Link(String),
    #[error("cannot carry {service}: {reason}")]
    Crossing { service: String, reason: String },
    #[error("cannot set up the bridge's wake-ups: {0}")]
    Wake(String),
    #[error("cannot start a bridge thread: {0}")]
    Thread(String),
    #[error(
        "another bridge ({node}) already carries namespace {namespace} on this host: run one per host"
    )]
    AlreadyBridged { namespace: String, node: String },
    #[error(
        "this telepass was built without the bridge: build it with `cargo build --profile dist --features bridge` (or `cargo install --path . --features bridge`)"
    )]
    NotBuilt,
    #[error(transparent)]
    Protocol(#[from] protocol::ProtocolError),
}

/// Makes any message one line (zenoh's errors can span several), without
/// the source location zenoh appends (` at /…/src/lib.rs:1486.`).
#[cfg(feature = "link")]
pub(crate) fn one_line(s: &str) -> String {
    let joined = s.split_whitespace().collect::<Vec<_>>().join(" ");
    match joined.rfind(" at /") {
        Some(i) if joined[i..].contains(".rs:") => joined[..i].to_string(),
        _ => joined,
    }
}
