//! iceoryx2 implementations of the ports: the samples are written straight
//! into a loaned shared-memory slot and read by copy out of the received one.
//!
//! A publisher whose hop crosses to another host (a bridge created the
//! hop's wake service, `protocol::services::bridge_wake_service`) notifies
//! the bridge after each sample ([`Wake`]), so the bridge sends it at once
//! instead of finding it at its next poll.

use core::fmt::Debug;

use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::{Node, ServiceName, ZeroCopySend, ipc};
use protocol::{Hop, ServiceQos, open_publisher, open_subscriber, service_name};

use crate::RuntimeError;
use crate::port::{Inbox, Outbox, RecvError};

pub type Pub<T> = Publisher<ipc::Service, T, ()>;
/// A process's iceoryx2 node (a side builds its device's ports on it).
pub type IoxNode = Node<ipc::Service>;
pub type Sub<T> = Subscriber<ipc::Service, T, ()>;

pub use protocol::publish;

#[derive(Debug)]
pub struct IoxInbox<T: Debug + ZeroCopySend + 'static>(pub Sub<T>);

#[derive(Debug)]
pub struct IoxOutbox<T: Debug + ZeroCopySend + 'static>(pub Pub<T>, Wake);

/// The notifier of a bridge's wake for one service, if a bridge carries it
/// to another host; otherwise nothing (a hop that stays on this host costs
/// no notification).
#[derive(Debug)]
pub struct Wake(Option<Notifier<ipc::Service>>);

impl Wake {
    /// Opens the wake of `{namespace}/{service}` if a bridge created it. A
    /// bridge started after this call is not woken by it (it finds the
    /// samples at its own poll period, `[bridge] poll_us`).
    pub fn open(node: &Node<ipc::Service>, namespace: &str, service: &str) -> Self {
        let full = service_name(namespace, service);
        let notifier = ServiceName::new(&protocol::services::bridge_wake_service(&full))
            .ok()
            .and_then(|name| node.service_builder(&name).event().open().ok())
            .and_then(|event| event.notifier_builder().create().ok());
        Self(notifier)
    }

    /// Wakes the bridge: one datagram when it is waiting, nothing more
    /// while an earlier notification is still pending.
    #[inline]
    pub fn notify(&self) {
        if let Some(n) = &self.0 {
            let _ = n.notify();
        }
    }

    /// Whether a bridge is there to be woken.
    pub fn is_open(&self) -> bool {
        self.0.is_some()
    }
}

impl<T: Debug + ZeroCopySend + Copy + 'static> Inbox<T> for IoxInbox<T> {
    #[inline]
    fn receive(&mut self) -> Result<Option<T>, RecvError> {
        match self.0.receive() {
            Ok(Some(s)) => Ok(Some(*s.payload())),
            Ok(None) => Ok(None),
            Err(_) => Err(RecvError),
        }
    }

    fn connect(&mut self) {
        let _ = self.0.update_connections();
    }
}

impl<T: Debug + ZeroCopySend + Copy + 'static> Outbox<T> for IoxOutbox<T> {
    #[inline]
    fn publish(&mut self, v: T) -> bool {
        // iceoryx2's allocation per loan is the library's, not the loop's.
        let sent = rtalloc::booked_as_ipc(|| publish(&self.0, v));
        if sent {
            self.1.notify();
        }
        sent
    }

    fn connect(&mut self) {
        let _ = self.0.update_connections();
    }
}

/// The subscriber of `hop` in `namespace`.
pub fn inbox<T: Debug + ZeroCopySend + Copy + 'static>(
    node: &Node<ipc::Service>,
    namespace: &str,
    hop: Hop,
) -> Result<IoxInbox<T>, RuntimeError> {
    inbox_of(node, namespace, hop.service(), &ServiceQos::DATA)
}

/// The publisher of `hop` in `namespace`.
pub fn outbox<T: Debug + ZeroCopySend + Copy + 'static>(
    node: &Node<ipc::Service>,
    namespace: &str,
    hop: Hop,
) -> Result<IoxOutbox<T>, RuntimeError> {
    outbox_of(node, namespace, hop.service(), &ServiceQos::DATA)
}

/// The subscriber of any `service` in `namespace` (the device protocol's).
pub fn inbox_of<T: Debug + ZeroCopySend + Copy + 'static>(
    node: &Node<ipc::Service>,
    namespace: &str,
    service: &str,
    qos: &ServiceQos,
) -> Result<IoxInbox<T>, RuntimeError> {
    Ok(IoxInbox(open_subscriber(node, namespace, service, qos)?))
}

/// The publisher of any `service` in `namespace`, waking a bridge that
/// carries it.
pub fn outbox_of<T: Debug + ZeroCopySend + Copy + 'static>(
    node: &Node<ipc::Service>,
    namespace: &str,
    service: &str,
    qos: &ServiceQos,
) -> Result<IoxOutbox<T>, RuntimeError> {
    Ok(IoxOutbox(
        open_publisher(node, namespace, service, qos)?,
        Wake::open(node, namespace, service),
    ))
}

impl<T: Debug + ZeroCopySend + 'static> IoxOutbox<T> {
    /// Whether a bridge carries this hop to another host (and is woken by
    /// each publish).
    pub fn wakes_bridge(&self) -> bool {
        self.1.is_open()
    }
}
