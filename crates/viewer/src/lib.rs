//! `telepass monitor --foxglove`: a live run in Foxglove or Lichtblick, over
//! the Foxglove WebSocket protocol (the official SDK's server, `foxglove`
//! 0.30), with the recording's topics, JSON and JSON Schemas
//! (`recording::channels`): a layout that opens a recording opens a live
//! run too.
//!
//! Off the real-time path by construction: the server reads only what the
//! processes publish on iceoryx2, the writer threads' `telemetry` frames and
//! the `status` heartbeats ([`source`]), as one more subscriber; a slow
//! viewer loses the oldest frames, a slow WebSocket client the oldest
//! messages of its own queue (the SDK's backlog), and no loop ever waits.
//!
//! - [`messages`]: frames and heartbeats to messages (no SDK, always built).
//! - [`source`]: the iceoryx2 subscribers.
//! - `server` and `log` (feature `server`): the SDK's server, one channel
//!   per topic, the SDK's log as `viewer:` lines (throttled). Without the
//!   feature [`run`] and [`Server::start`] say how to get a build with it:
//!   the SDK brings tokio and a WebSocket stack, and `telepass sim` needs
//!   neither.

mod error;
#[cfg(feature = "server")]
mod log;
pub mod messages;
#[cfg(feature = "server")]
mod server;
pub mod source;

use std::net::{IpAddr, Ipv4Addr, SocketAddr, ToSocketAddrs};

pub use error::ViewerError;
#[cfg(feature = "server")]
pub use server::Server;

/// Where the server listens unless told: loopback only.
pub const DEFAULT_ADDR: SocketAddr = SocketAddr::new(IpAddr::V4(Ipv4Addr::LOCALHOST), 8765);

/// Whether this build serves (the `server` feature).
pub const SERVES: bool = cfg!(feature = "server");

/// What one server serves, and where.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ViewerSpec {
    pub namespace: String,
    pub addr: SocketAddr,
}

/// `HOST:PORT` or `PORT` (then on loopback); port 0 picks a free one.
pub fn parse_addr(text: &str) -> Result<SocketAddr, ViewerError> {
    let bad = |why: &str| ViewerError::Addr {
        given: text.to_string(),
        why: why.to_string(),
    };
    let t = text.trim();
    if t.is_empty() {
        return Err(bad("empty"));
    }
    if let Ok(port) = t.parse::<u16>() {
        return Ok(SocketAddr::new(DEFAULT_ADDR.ip(), port));
    }
    if let Ok(a) = t.parse::<SocketAddr>() {
        return Ok(a);
    }
    // A host name (localhost): resolved once, the first address taken.
    t.to_socket_addrs()
        .map_err(|e| bad(&e.to_string()))?
        .next()
        .ok_or_else(|| bad("resolves to no address"))
}

/// The warning a non-loopback address deserves (None on loopback).
pub fn exposure_warning(addr: &SocketAddr) -> Option<String> {
    (!addr.ip().is_loopback()).then(|| {
        format!(
            "viewer: warning: listening on {addr}, reachable from other hosts: the protocol has \
             no authentication, anyone who can connect sees the whole run"
        )
    })
}

/// Without the `server` feature: a server that never starts, and says how
/// to get a build whose does.
#[cfg(not(feature = "server"))]
#[derive(Debug)]
pub struct Server;

#[cfg(not(feature = "server"))]
impl Server {
    pub fn start(_spec: &ViewerSpec) -> Result<Self, ViewerError> {
        Err(ViewerError::NotBuilt)
    }

    pub fn ended(&self) -> bool {
        true
    }

    pub fn stop(self) -> Result<(), ViewerError> {
        Ok(())
    }
}

/// Serves `spec` until SIGINT/SIGTERM.
pub fn run(spec: &ViewerSpec) -> Result<(), ViewerError> {
    let server = Server::start(spec)?;
    while !rt::signals::stop_requested() && !server.ended() {
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    server.stop()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn addresses_default_to_loopback_and_say_why_when_wrong() {
        assert_eq!(
            parse_addr("9000").unwrap(),
            "127.0.0.1:9000".parse().unwrap()
        );
        assert_eq!(
            parse_addr("0.0.0.0:1").unwrap(),
            "0.0.0.0:1".parse().unwrap()
        );
        assert!(parse_addr("localhost:8765").unwrap().ip().is_loopback());
        let e = parse_addr("nowhere:x").unwrap_err().to_string();
        assert!(e.contains("nowhere:x") && e.contains("HOST:PORT"), "{e}");
        assert!(parse_addr("").is_err());
        assert!(exposure_warning(&DEFAULT_ADDR).is_none());
        let w = exposure_warning(&"0.0.0.0:8765".parse().unwrap()).unwrap();
        assert!(w.contains("no authentication"), "{w}");
    }
}
