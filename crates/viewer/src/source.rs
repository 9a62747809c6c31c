//! The server's only input: the namespace's `telemetry` frames and `status`
//! heartbeats on iceoryx2. Like the terminal monitor it attaches once the
//! namespace has a node and is a plain subscriber: the writers publish with
//! safe overflow (a slow viewer loses the oldest frames, never blocks a
//! writer) and the loops never see it at all.

use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::{Node, ipc};
use protocol::{
    SERVICE_STATUS, SERVICE_TELEMETRY, ServiceQos, StatusSample, TelemetryFrame, cleanup_namespace,
    listed_nodes, make_node, open_subscriber,
};

use crate::error::ViewerError;
use crate::messages::{Frames, Message, status_message};

type Sub<T> = Subscriber<ipc::Service, T, ()>;

struct Attached {
    frames: Sub<TelemetryFrame>,
    status: Sub<StatusSample>,
    // Dropped last: ports before their node.
    _node: Node<ipc::Service>,
}

/// Subscriptions to one namespace, made when it appears.
pub struct Source {
    namespace: String,
    attached: Option<Attached>,
    pub frames: Frames,
}

impl std::fmt::Debug for Source {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Source")
            .field("namespace", &self.namespace)
            .field("attached", &self.attached.is_some())
            .finish_non_exhaustive()
    }
}

impl Source {
    pub fn new(namespace: &str) -> Self {
        Self {
            namespace: namespace.to_string(),
            attached: None,
            frames: Frames::default(),
        }
    }

    /// Attaches if the namespace now has nodes; hands every message that
    /// arrived to `out`. Returns whether it is attached.
    pub fn poll(&mut self, out: &mut dyn FnMut(Message)) -> Result<bool, ViewerError> {
        if self.attached.is_none() {
            if listed_nodes(&self.namespace)? == 0 {
                return Ok(false);
            }
            let ns = self.namespace.as_str();
            let node = make_node(ns, &format!("viewer_{}", std::process::id()))?;
            self.attached = Some(Attached {
                frames: open_subscriber(&node, ns, SERVICE_TELEMETRY, &ServiceQos::TELEMETRY)?,
                status: open_subscriber(&node, ns, SERVICE_STATUS, &ServiceQos::STATUS)?,
                _node: node,
            });
        }
        let Some(a) = &self.attached else {
            return Ok(false);
        };
        while let Ok(Some(s)) = a.status.receive() {
            if let Some(m) = status_message(s.payload()) {
                out(m);
            }
        }
        while let Ok(Some(f)) = a.frames.receive() {
            if let Some(m) = self.frames.push(f.payload()) {
                out(m);
            }
        }
        Ok(true)
    }
}

impl Drop for Source {
    /// Leaves nothing behind: once the viewer's node is gone, a namespace
    /// with no other node is removed (the viewer may have outlived the run).
    fn drop(&mut self) {
        if self.attached.take().is_some() {
            let _ = cleanup_namespace(&self.namespace);
        }
    }
}
