//! The monitor's only input: the namespace's `status` and `stats` services
//! on iceoryx2 (never a process's files). It attaches once the namespace
//! has a node, so a monitor started before the deployment waits for it, and
//! it is a plain subscriber: publishers never block on it (safe overflow) and
//! it sends nothing, so the loops it watches do the same work as without it.

use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::{Node, ipc};
use protocol::{
    SERVICE_STATS, SERVICE_STATUS, ServiceQos, StatsSample, StatusSample, cleanup_namespace,
    listed_nodes, make_node, open_subscriber,
};

use crate::error::MonitorError;
use crate::model::Deployment;

type Sub<T> = Subscriber<ipc::Service, T, ()>;

struct Attached {
    status: Sub<StatusSample>,
    stats: Sub<StatsSample>,
    // Dropped last: ports before their node.
    _node: Node<ipc::Service>,
}

/// Subscriptions to one namespace, made when it appears.
pub struct Source {
    namespace: String,
    attached: Option<Attached>,
}

impl std::fmt::Debug for Source {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Source")
            .field("namespace", &self.namespace)
            .field("attached", &self.attached.is_some())
            .finish()
    }
}

impl Source {
    pub fn new(namespace: &str) -> Self {
        Self {
            namespace: namespace.to_string(),
            attached: None,
        }
    }

    pub fn attached(&self) -> bool {
        self.attached.is_some()
    }

    /// Attaches if the namespace now has nodes, then moves every sample that
    /// arrived into `d`. Returns whether it is attached.
    pub fn poll(&mut self, d: &mut Deployment) -> Result<bool, MonitorError> {
        if self.attached.is_none() {
            if listed_nodes(&self.namespace)? == 0 {
                return Ok(false);
            }
            let node = make_node(&self.namespace, &format!("monitor_{}", std::process::id()))?;
            self.attached = Some(Attached {
                status: open_subscriber(
                    &node,
                    &self.namespace,
                    SERVICE_STATUS,
                    &ServiceQos::STATUS,
                )?,
                stats: open_subscriber(&node, &self.namespace, SERVICE_STATS, &ServiceQos::STATS)?,
                _node: node,
            });
        }
        let Some(a) = &self.attached else {
            return Ok(false);
        };
        let now = rt::now_ns();
        while let Ok(Some(s)) = a.status.receive() {
            d.on_status(s.payload(), now);
        }
        while let Ok(Some(s)) = a.stats.receive() {
            d.on_stats(s.payload());
        }
        d.tick(now);
        Ok(true)
    }
}

impl Drop for Source {
    /// Leaves nothing behind: once the monitor's node is gone, a namespace
    /// with no other node is removed (the monitor may have outlived the run).
    fn drop(&mut self) {
        if self.attached.take().is_some() {
            let _ = cleanup_namespace(&self.namespace);
        }
    }
}
