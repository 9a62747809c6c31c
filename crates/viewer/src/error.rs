//! Errors of the live server: its address, iceoryx2, the WebSocket server.

#[derive(Debug, thiserror::Error)]
pub enum ViewerError {
    /// A build without the `server` feature (the binary's `foxglove`).
    #[error(
        "this telepass was built without the Foxglove server; build one with \
         `cargo build --release --features foxglove` (or `--profile dist --features foxglove`)"
    )]
    NotBuilt,
    #[error("--foxglove {given:?}: {why} (expected HOST:PORT or PORT, e.g. 127.0.0.1:8765)")]
    Addr { given: String, why: String },
    #[error(transparent)]
    Protocol(#[from] protocol::ProtocolError),
    #[error("the Foxglove server on {addr}: {why}")]
    Server { addr: String, why: String },
    #[error("the viewer's thread: {0}")]
    Thread(String),
}
