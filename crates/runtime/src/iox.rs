//! iceoryx2 implementations of the ports: the samples are written straight
//! into a loaned shared-memory slot and read by copy out of the received one.

use core::fmt::Debug;

use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::{Node, ZeroCopySend, ipc};
use protocol::{Hop, ServiceQos, open_publisher, open_subscriber};

use crate::RuntimeError;
use crate::port::{Inbox, Outbox, RecvError};

pub type Pub<T> = Publisher<ipc::Service, T, ()>;
pub type Sub<T> = Subscriber<ipc::Service, T, ()>;

pub use protocol::publish;

#[derive(Debug)]
pub struct IoxInbox<T: Debug + ZeroCopySend + 'static>(pub Sub<T>);

#[derive(Debug)]
pub struct IoxOutbox<T: Debug + ZeroCopySend + 'static>(pub Pub<T>);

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
        publish(&self.0, v)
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
    Ok(IoxInbox(open_subscriber(
        node,
        namespace,
        hop.service(),
        &ServiceQos::DATA,
    )?))
}

/// The publisher of `hop` in `namespace`.
pub fn outbox<T: Debug + ZeroCopySend + Copy + 'static>(
    node: &Node<ipc::Service>,
    namespace: &str,
    hop: Hop,
) -> Result<IoxOutbox<T>, RuntimeError> {
    Ok(IoxOutbox(open_publisher(
        node,
        namespace,
        hop.service(),
        &ServiceQos::DATA,
    )?))
}
