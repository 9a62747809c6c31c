//! Errors of the monitor (attaching, the terminal); a monitor never fails
//! because of what it reads.

#[derive(Debug, thiserror::Error)]
pub enum MonitorError {
    #[error("{0}")]
    Ipc(#[from] protocol::ProtocolError),
    #[error("terminal: {0}")]
    Terminal(#[from] std::io::Error),
    #[error(
        "namespace {namespace:?} has no iceoryx2 node (waited {waited_s:.1} s): is the deployment running?"
    )]
    NoDeployment { namespace: String, waited_s: f64 },
}
