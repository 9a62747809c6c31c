//! The carrier the link runs on: iceoryx2's Zenoh carrier for what the
//! link does well (offers on Zenoh's liveliness keys, descriptors through
//! queryables), but not for the frames of publish-subscribe services.
//!
//! The link drives its bridges' ports and channels only from
//! `Link::propagate`, which takes the link by `&mut` like `discover`; a
//! discovery (tens to hundreds of milliseconds) would hold every frame.
//! So the channel the link gets for a publish-subscribe service is a stub
//! that moves nothing, and records the service in a [`Registry`]; the
//! bridge opens a crossing of its own for each entry ([`crate::crossing`])
//! and drives it off the link. Event services keep the carrier's channel
//! (telepass has none; the link propagates them at its own pace).

use std::cell::RefCell;
use std::collections::BTreeMap;
use std::rc::Rc;

use iceoryx2::service::service_hash::ServiceHash;
use iceoryx2_bb_elementary::generation::Generation;
use iceoryx2_integrations_zenoh_link_carrier::{
    AnnouncementError, ChannelError, ChannelSendError, ZenohCarrier, ZenohChannel,
};
use iceoryx2_link_backend::service_description::{ServiceDescriptor, ServiceTypes};
use iceoryx2_link_carrier::{Announcement, Carrier, Channel, Frame, Offer};

/// The publish-subscribe services the link has a bridge of, by hash, each
/// with the id of the channel it was opened with (a bridge reopened for a
/// new resolution gets a new one).
#[derive(Debug, Default)]
pub(crate) struct Registry {
    next: u64,
    pub open: BTreeMap<ServiceHash, (u64, ServiceDescriptor)>,
}

pub(crate) type Shared = Rc<RefCell<Registry>>;

/// [`ZenohCarrier`] with the publish-subscribe channels left to the bridge.
pub(crate) struct SplitCarrier {
    inner: ZenohCarrier,
    registry: Shared,
}

impl SplitCarrier {
    pub(crate) fn new(inner: ZenohCarrier, registry: Shared) -> Self {
        Self { inner, registry }
    }
}

/// A bridge's channel: the carrier's own for events, a stub for
/// publish-subscribe services (their crossing moves the frames).
pub(crate) enum SplitChannel {
    Zenoh(ZenohChannel),
    Stub {
        hash: ServiceHash,
        id: u64,
        registry: Shared,
    },
}

impl Drop for SplitChannel {
    fn drop(&mut self) {
        if let SplitChannel::Stub { hash, id, registry } = self {
            let mut r = registry.borrow_mut();
            if r.open.get(hash).is_some_and(|(open, _)| open == id) {
                r.open.remove(hash);
            }
        }
    }
}

impl Channel for SplitChannel {
    type Error = ChannelSendError;

    fn send(&mut self, frame: Frame<'_>) -> Result<(), Self::Error> {
        match self {
            SplitChannel::Zenoh(c) => c.send(frame),
            // The crossing sent it already, from its own subscriber.
            SplitChannel::Stub { .. } => Ok(()),
        }
    }

    fn receive<R>(&mut self, on_frame: impl FnOnce(&[u8]) -> R) -> Result<Option<R>, Self::Error> {
        match self {
            SplitChannel::Zenoh(c) => c.receive(on_frame),
            SplitChannel::Stub { .. } => Ok(None),
        }
    }
}

impl Carrier for SplitCarrier {
    type AnnouncementError = AnnouncementError;
    type ListError = core::convert::Infallible;
    type ChannelError = ChannelError;
    type Channel = SplitChannel;

    fn announce(&mut self, announcement: Announcement) -> Result<(), Self::AnnouncementError> {
        self.inner.announce(announcement)
    }

    fn generation(&self) -> Generation {
        self.inner.generation()
    }

    fn offers(&self, callback: &mut dyn FnMut(Offer)) -> Result<(), Self::ListError> {
        self.inner.offers(callback)
    }

    fn open_channel(
        &mut self,
        descriptor: &ServiceDescriptor,
    ) -> Result<Self::Channel, Self::ChannelError> {
        if let ServiceTypes::Event = descriptor.types {
            return self.inner.open_channel(descriptor).map(SplitChannel::Zenoh);
        }
        let mut r = self.registry.borrow_mut();
        r.next += 1;
        let id = r.next;
        r.open.insert(descriptor.hash, (id, descriptor.clone()));
        Ok(SplitChannel::Stub {
            hash: descriptor.hash,
            id,
            registry: self.registry.clone(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use iceoryx2::prelude::{MessagingPattern, ServiceName, ipc};
    use iceoryx2::service::Service;

    fn entry(name: &str) -> (ServiceHash, ServiceDescriptor) {
        let name = ServiceName::new(name).unwrap();
        let hash = ServiceHash::new::<<ipc::Service as Service>::ServiceNameHasher>(
            &name,
            MessagingPattern::PublishSubscribe,
        );
        let d = ServiceDescriptor {
            name,
            hash,
            types: ServiceTypes::Event,
        };
        (hash, d)
    }

    #[test]
    fn a_closed_bridge_leaves_the_registry_and_a_stale_stub_takes_no_newer_entry() {
        let registry = Shared::default();
        let (hash, d) = entry("t/status");
        registry.borrow_mut().open.insert(hash, (2, d));
        let stale = SplitChannel::Stub {
            hash,
            id: 1,
            registry: registry.clone(),
        };
        drop(stale);
        assert!(registry.borrow().open.contains_key(&hash));
        let current = SplitChannel::Stub {
            hash,
            id: 2,
            registry: registry.clone(),
        };
        drop(current);
        assert!(registry.borrow().open.is_empty());
    }
}
