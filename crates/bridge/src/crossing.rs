//! One publish-subscribe service crossing the hosts: the data path's own
//! subscriber on it (and a publisher while frames come in) and a Zenoh
//! publisher and subscriber on its key.
//!
//! The ports are on the link's node (a thread-safe one), so the link's
//! discovery does not take them for a local user of the service (a mirror
//! held only by them goes when its last real user goes) and the data path
//! skips what they published. Inbound frames are published into the local
//! service from inside the Zenoh subscriber's callback, on Zenoh's receive
//! thread: no inbox to overflow and no loop to wait for. Outbound samples
//! are taken by the data path's thread when a publisher wakes it
//! ([`Outbound::drain`]). Frames are the link's (`iceoryx2_link_carrier::
//! Frame`: user header then payload), on a key naming the service and a
//! fingerprint of its types, so a peer with other types never exchanges
//! samples with it (the link reports it as a type error).

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

use iceoryx2::identifiers::UniqueNodeId;
use iceoryx2::node::Node;
use iceoryx2::prelude::{
    AllocationStrategy, CallbackProgression, PayloadHeader, PortFactory as _, ipc_threadsafe,
};
use iceoryx2::service::port_factory::publish_subscribe::PortFactory;
use iceoryx2::service::static_config::message_type_details::TypeVariant;
use iceoryx2_link_backend::service_description::{
    PublishSubscribeTypes, ServiceDescriptor, ServiceTypes,
};
use iceoryx2_link_backend::wire::publish_subscribe::{
    Header, Payload, Publisher, Subscriber, initialize_sample, payload_bytes, user_header_bytes,
};
use iceoryx2_link_carrier::Frame;
use zenoh::Wait;
use zenoh::key_expr::OwnedKeyExpr;
use zenoh::qos::{CongestionControl, Priority};
use zenoh::sample::Locality;

use crate::error::BridgeError;

/// The link's service variant: its ports may be used from any thread.
pub(crate) type S = ipc_threadsafe::Service;

/// What went wrong on the data path, counted where it happens (Zenoh's
/// threads, the data path's) and reported once a second by the bridge.
#[derive(Debug, Default)]
pub(crate) struct Counters {
    /// Inbound frames not delivered locally (malformed, or no sample to
    /// loan).
    pub dropped_in: AtomicU64,
    /// Outbound frames Zenoh refused.
    pub failed_out: AtomicU64,
    /// Local receives that failed.
    pub receive_errors: AtomicU64,
}

/// The half the discovery thread keeps: the Zenoh subscriber whose
/// callback publishes what arrives, while someone here reads the service.
pub(crate) struct Inbound {
    name: String,
    service: PortFactory<S, Payload, Header>,
    key: OwnedKeyExpr,
    types: PublishSubscribeTypes,
    own: UniqueNodeId,
    /// A data hop subscribes to the peer's frames only while a process here
    /// reads it: a hop that stays on the peer's host (the shim's, with the
    /// shim there) is then never sent here. Hops have no history, so a
    /// reader misses nothing it could have had; `status`, `control` (whose
    /// history a late reader gets) and the rest are always subscribed.
    gated: bool,
    subscriber: Option<zenoh::pubsub::Subscriber<()>>,
}

impl Inbound {
    /// Whether a port of another node than the link's reads the service.
    fn read_here(&self) -> bool {
        let mut found = false;
        self.service.dynamic_config().list_subscribers(|s| {
            found = s.node_id != self.own;
            if found {
                CallbackProgression::Stop
            } else {
                CallbackProgression::Continue
            }
        });
        found
    }

    pub(crate) fn subscribed(&self) -> bool {
        self.subscriber.is_some()
    }

    /// Subscribes to the peer's frames when they are wanted here, stops
    /// when not; true if it changed.
    pub(crate) fn tend(
        &mut self,
        session: &zenoh::Session,
        counters: &Arc<Counters>,
    ) -> Result<bool, BridgeError> {
        let want = !self.gated || self.read_here();
        if want == self.subscriber.is_some() {
            return Ok(false);
        }
        if !want {
            self.subscriber = None;
            return Ok(true);
        }
        // Opened here, on the discovery thread, not with the first frame on
        // Zenoh's receive thread: an open takes milliseconds (more in a
        // debug build) and would hold every inbound frame meanwhile.
        let publisher = self
            .service
            .publisher_builder()
            .allocation_strategy(AllocationStrategy::PowerOfTwo)
            .create()
            .map_err(|e| BridgeError::Crossing {
                service: self.name.clone(),
                reason: format!("{e:?}"),
            })?;
        let inlet = Inlet {
            publisher,
            types: self.types.clone(),
        };
        let dropped = counters.clone();
        let sub = session
            .declare_subscriber(self.key.clone())
            .allowed_origin(Locality::Remote)
            .callback(move |sample| {
                let bytes = sample.payload().to_bytes();
                if !inlet.deliver(&bytes) {
                    dropped.dropped_in.fetch_add(1, Ordering::Relaxed);
                }
            })
            .wait()
            .map_err(|e| BridgeError::Crossing {
                service: self.name.clone(),
                reason: e.to_string(),
            })?;
        self.subscriber = Some(sub);
        Ok(true)
    }
}

/// The half the data path drives: local samples out to the peers.
pub(crate) struct Outbound {
    subscriber: Subscriber<S>,
    publisher: zenoh::pubsub::Publisher<'static>,
    header_size: usize,
    /// The link's node, which published what came in.
    own: UniqueNodeId,
    counters: Arc<Counters>,
}

impl Outbound {
    /// Sends every pending local sample to the peers; how many it sent.
    pub(crate) fn drain(&mut self) -> usize {
        let mut sent = 0;
        loop {
            let bytes = match self.subscriber.receive() {
                Ok(Some(sample)) => {
                    if sample.header().node_id() == self.own {
                        continue;
                    }
                    // SAFETY: header_size is this service's user header size,
                    // from the descriptor the subscriber was opened with.
                    let header =
                        unsafe { user_header_bytes(sample.user_header(), self.header_size) };
                    Frame {
                        header,
                        payload: payload_bytes(sample.payload()),
                    }
                    .to_bytes()
                }
                Ok(None) => return sent,
                Err(_) => {
                    self.counters.receive_errors.fetch_add(1, Ordering::Relaxed);
                    return sent;
                }
            };
            if self.publisher.put(bytes).wait().is_err() {
                self.counters.failed_out.fetch_add(1, Ordering::Relaxed);
            }
            sent += 1;
        }
    }
}

/// The Zenoh key of a service's frames: its hash and a fingerprint of its
/// types (FNV-1a of their JSON: the same on every host of one build).
pub(crate) fn key(d: &ServiceDescriptor) -> Result<OwnedKeyExpr, BridgeError> {
    let types = serde_json::to_vec(&d.types).map_err(|e| crossing_error(d, &e))?;
    let fp = types.iter().fold(0xcbf2_9ce4_8422_2325_u64, |h, b| {
        (h ^ u64::from(*b)).wrapping_mul(0x0000_0100_0000_01b3)
    });
    OwnedKeyExpr::try_from(format!("telepass/bridge/v1/{}/{fp:016x}", d.hash.as_str()))
        .map_err(|e| crossing_error(d, &e))
}

/// Zenoh's per-sample options of a crossing's frames.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FrameQos {
    pub priority: Priority,
    pub congestion: CongestionControl,
    pub express: bool,
}

/// The options of `service`'s frames: the data hops at the highest data
/// priority, so a burst of anything else does not queue ahead of them;
/// dropped, not blocking, when the link is congested (the watchdogs handle
/// a loss, a blocked data path would stall every hop). Not `express`: an
/// express frame takes a batch of its own, the queue of a priority holds
/// two, and a third frame within the time Zenoh's writer takes to send
/// them waits 1 ms and is dropped, silently (commands lost in bursts of 2–5
/// under load, seen in `tests/bridge_two_hosts.rs`); batched, a frame goes
/// out as soon as the writer is free all the same.
pub fn frame_qos(service: &str) -> FrameQos {
    FrameQos {
        priority: if is_hop(service) {
            Priority::RealTime
        } else {
            Priority::DEFAULT
        },
        congestion: CongestionControl::Drop,
        express: false,
    }
}

/// Whether `service` (a full name) is one of the data hops.
pub(crate) fn is_hop(service: &str) -> bool {
    protocol::Hop::ALL
        .iter()
        .any(|h| service.ends_with(&format!("/{}", h.service())))
}

fn crossing_error(d: &ServiceDescriptor, e: &dyn std::fmt::Display) -> BridgeError {
    BridgeError::Crossing {
        service: d.name.as_str().to_string(),
        reason: e.to_string(),
    }
}

/// Opens the crossing of the bridged service `d` on the link's `node`.
pub(crate) fn open(
    node: &Node<S>,
    session: &zenoh::Session,
    d: &ServiceDescriptor,
    counters: &Arc<Counters>,
) -> Result<(Inbound, Outbound), BridgeError> {
    let fail = |e: &dyn std::fmt::Debug| crossing_error(d, &format!("{e:?}"));
    let ServiceTypes::PublishSubscribe(types) = &d.types else {
        return Err(crossing_error(d, &"not a publish-subscribe service"));
    };
    let (payload, user_header) = types.type_details().map_err(|e| fail(&e))?;
    // SAFETY: the type details come from the descriptor of this very
    // service, which the link's own ports opened it with; the untyped
    // markers stand in for the real types, as in the link's ports.
    let builder = unsafe {
        node.service_builder(&d.name)
            .publish_subscribe::<Payload>()
            .user_header::<Header>()
            .__internal_set_user_header_type_details(&user_header)
            .__internal_set_payload_type_details(&payload)
    };
    // Opened, never created: the link's ports hold the service.
    let service = builder.open().map_err(|e| fail(&e))?;
    let subscriber = service
        .subscriber_builder()
        .create()
        .map_err(|e| fail(&e))?;
    let key = key(d)?;
    let q = frame_qos(d.name.as_str());
    let zpub = session
        .declare_publisher(key.clone())
        .allowed_destination(Locality::Remote)
        .priority(q.priority)
        .congestion_control(q.congestion)
        .express(q.express)
        .wait()
        .map_err(|e| crossing_error(d, &e))?;
    let mut inbound = Inbound {
        name: d.name.as_str().to_string(),
        service,
        key,
        types: types.clone(),
        own: *node.id(),
        gated: is_hop(d.name.as_str()),
        subscriber: None,
    };
    inbound.tend(session, counters)?;
    Ok((
        inbound,
        Outbound {
            subscriber,
            publisher: zpub,
            header_size: types_header_size(&d.types),
            own: *node.id(),
            counters: counters.clone(),
        },
    ))
}

fn types_header_size(types: &ServiceTypes) -> usize {
    match types {
        ServiceTypes::PublishSubscribe(t) => t.user_header.size,
        ServiceTypes::Event => 0,
    }
}

/// Where inbound frames go: the local service, through a publisher of its
/// own, which exists only while the crossing subscribes to the peer's
/// frames (a hop's publishing side has none).
struct Inlet {
    publisher: Publisher<S>,
    types: PublishSubscribeTypes,
}

impl Inlet {
    /// Publishes one inbound frame into the local service; false if it
    /// does not fit the service or no sample could be loaned.
    fn deliver(&self, bytes: &[u8]) -> bool {
        let types = &self.types;
        let Ok(frame) = Frame::parse(bytes, types) else {
            return false;
        };
        let publisher = &self.publisher;
        let elements = match types.payload.variant {
            TypeVariant::FixedSize => 1,
            // `parse` checked the payload is whole elements of a non-zero size.
            TypeVariant::Dynamic => frame.payload.len() / types.payload.size.max(1),
        };
        // SAFETY: the publisher was created for the untyped payload marker
        // with this service's type details.
        let Ok(slot) = (unsafe { publisher.loan_custom_payload(elements) }) else {
            return false;
        };
        // SAFETY: `parse` checked the header is the service's user header
        // size and the payload whole elements; the loan holds that many.
        let sample = unsafe { initialize_sample(slot, frame.header, frame.payload) };
        sample.send().is_ok()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_data_hops_go_first_and_no_frame_takes_a_batch_alone() {
        let q = frame_qos("ns/command/master_to_slave");
        assert_eq!(q.priority, Priority::RealTime);
        assert!(!q.express);
        assert_eq!(q.congestion, CongestionControl::Drop);
        assert_eq!(frame_qos("ns/status").priority, Priority::DEFAULT);
    }
}
