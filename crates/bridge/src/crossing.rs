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
//!
//! Each frame a bridge sends carries, as its Zenoh attachment, the sending
//! crossing's token and a counter ([`Stamp`]); the receiving crossing counts
//! the gaps ([`Gaps`]): a frame lost between the bridges is reported even
//! when no layer below knew it was lost (Zenoh's TLS link lost single
//! frames without a trace until third_party/zenoh-link-tls was patched, and
//! its low-latency transport has no drop counter of its own). The frame
//! itself stays the link's, so another Zenoh client can still publish on
//! the key (its frames, without a stamp, are delivered but not counted).

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex, PoisonError};

use iceoryx2::identifiers::UniqueNodeId;
use iceoryx2::node::Node;
use iceoryx2::prelude::{
    AllocationStrategy, CallbackProgression, PayloadHeader, PortFactory as _, ipc_threadsafe,
};
use iceoryx2::service::port_factory::publish_subscribe::PortFactory;
use iceoryx2::service::static_config::message_type_details::TypeVariant;
use iceoryx2_link_backend::service_description::{
    PublishSubscribeTypes, ServiceDescription, ServiceDescriptor, ServiceTypes,
};
use iceoryx2_link_backend::wire::publish_subscribe::{
    Header, Payload, Publisher, Subscriber, initialize_sample, payload_bytes, user_header_bytes,
};
use iceoryx2_link_carrier::Frame;
use zenoh::Wait;
use zenoh::key_expr::OwnedKeyExpr;
use zenoh::qos::{CongestionControl, Priority};
use zenoh::sample::Locality;

use crate::backlog::{Backlog, Overflowed};
use crate::error::BridgeError;

/// The link's service variant: its ports may be used from any thread.
pub(crate) type S = ipc_threadsafe::Service;

/// What went wrong on the data path, counted where it happens (Zenoh's
/// threads, the data path's) and reported once a second by the bridge.
#[derive(Debug, Default)]
pub(crate) struct Counters {
    /// Inbound frames not delivered locally: no sample to loan, or the
    /// local send failed.
    pub dropped_in: AtomicU64,
    /// Inbound frames rejected before any local port saw them: their size
    /// does not fit the service's types (a header or payload too short, too
    /// long, or not whole elements).
    pub malformed_in: AtomicU64,
    /// Outbound frames Zenoh refused.
    pub failed_out: AtomicU64,
    /// Local receives that failed.
    pub receive_errors: AtomicU64,
    /// Per service, frames of the peers' bridges that never arrived (gaps
    /// in their counters).
    lost: Mutex<BTreeMap<String, Arc<AtomicU64>>>,
    /// Per service, the seq ranges a hop's own subscriber here may have
    /// overwritten (`backlog`), and its queue length.
    overflowed: Mutex<BTreeMap<String, Overflowed>>,
}

impl Counters {
    /// The lost-frame counter of `service` (one per service, however often
    /// its crossing subscribes again).
    fn lost_of(&self, service: &str) -> Arc<AtomicU64> {
        self.lost
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .entry(service.to_string())
            .or_default()
            .clone()
    }

    /// The frames lost per service since the last call, those with any.
    pub(crate) fn take_lost(&self) -> Vec<(String, u64)> {
        self.lost
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .iter()
            .map(|(s, n)| (s.clone(), n.swap(0, Ordering::Relaxed)))
            .filter(|(_, n)| *n > 0)
            .collect()
    }

    fn overflowed(&self, service: &str, capacity: u64, first: u64, last: u64) {
        let mut m = self
            .overflowed
            .lock()
            .unwrap_or_else(PoisonError::into_inner);
        let o = m.entry(service.to_string()).or_default();
        o.capacity = capacity;
        match o.ranges.last_mut() {
            Some(r) if r.1.saturating_add(1) == first => r.1 = last,
            _ => o.ranges.push((first, last)),
        }
    }

    /// The seq ranges per service since the last call, with the queue
    /// length, those with any.
    pub(crate) fn take_overflowed(&self) -> BTreeMap<String, Overflowed> {
        let mut m = self
            .overflowed
            .lock()
            .unwrap_or_else(PoisonError::into_inner);
        std::mem::take(&mut *m)
    }
}

/// The attachment of a crossing's frames: the sending crossing's token and
/// its frame counter (from 1), little-endian.
const STAMP_LEN: usize = 16;

/// A crossing's outbound frame counter.
#[derive(Debug)]
pub(crate) struct Stamp {
    /// Tells this crossing's frames from any other sender's on the key:
    /// the session's id and the crossing's number in this process, hashed.
    token: u64,
    sent: u64,
}

impl Stamp {
    fn new(session: &zenoh::Session) -> Self {
        static OPENED: AtomicU64 = AtomicU64::new(0);
        let n = OPENED.fetch_add(1, Ordering::Relaxed);
        let id = format!("{}/{n}", session.zid());
        Self {
            token: fnv1a(id.as_bytes()),
            sent: 0,
        }
    }

    /// The attachment of the next frame.
    fn next(&mut self) -> [u8; STAMP_LEN] {
        self.sent += 1;
        frame_stamp(self.token, self.sent)
    }
}

/// The attachment a bridge puts on the `n`-th frame (from 1) of the
/// crossing `token` (what a test posing as a bridge sends).
pub fn frame_stamp(token: u64, n: u64) -> [u8; STAMP_LEN] {
    let mut a = [0; STAMP_LEN];
    a[..8].copy_from_slice(&token.to_le_bytes());
    a[8..].copy_from_slice(&n.to_le_bytes());
    a
}

/// What an inbound crossing has seen of each sender's counter.
#[derive(Debug, Default)]
pub(crate) struct Gaps {
    last: BTreeMap<u64, u64>,
}

/// More senders than a key ever has (a bridge per peer host, each crossing
/// reopened now and then): beyond, the oldest tokens are forgotten.
const SENDERS_KEPT: usize = 64;

impl Gaps {
    /// Takes in one frame's attachment; how many of that sender's frames
    /// went missing just before it. A sender's first frame counts none
    /// (what it sent before this crossing subscribed was never due here);
    /// an attachment that is not a stamp counts none.
    pub(crate) fn observe(&mut self, attachment: &[u8]) -> u64 {
        let Ok(stamp) = <[u8; STAMP_LEN]>::try_from(attachment) else {
            return 0;
        };
        let mut half = [0; 8];
        half.copy_from_slice(&stamp[..8]);
        let token = u64::from_le_bytes(half);
        half.copy_from_slice(&stamp[8..]);
        let n = u64::from_le_bytes(half);
        match self.last.get_mut(&token) {
            Some(prev) if n > *prev => {
                let missing = n - *prev - 1;
                *prev = n;
                missing
            }
            // Zenoh's links deliver in order: nothing behind, count nothing.
            Some(_) => 0,
            None => {
                if self.last.len() >= SENDERS_KEPT {
                    self.last.pop_first();
                }
                self.last.insert(token, n);
                0
            }
        }
    }
}

/// FNV-1a, 64 bits.
fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325_u64, |h, b| {
        (h ^ u64::from(*b)).wrapping_mul(0x0000_0100_0000_01b3)
    })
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
        let counted = counters.clone();
        let lost = counters.lost_of(&self.name);
        // Zenoh calls back from one receive thread per peer: a lock no one
        // else waits for, in the common case of one peer.
        let gaps = Mutex::new(Gaps::default());
        let sub = session
            .declare_subscriber(self.key.clone())
            .allowed_origin(Locality::Remote)
            .callback(move |sample| {
                if let Some(a) = sample.attachment() {
                    let missing = gaps
                        .lock()
                        .unwrap_or_else(PoisonError::into_inner)
                        .observe(&a.to_bytes());
                    if missing > 0 {
                        lost.fetch_add(missing, Ordering::Relaxed);
                    }
                }
                let bytes = sample.payload().to_bytes();
                let counter = match inlet.deliver(&bytes) {
                    Ok(()) => return,
                    Err(Undelivered::Malformed) => &counted.malformed_in,
                    Err(Undelivered::NoSample) => &counted.dropped_in,
                };
                counter.fetch_add(1, Ordering::Relaxed);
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
    stamp: Stamp,
    /// A hop's: its name and the watch on the seqs taken.
    backlog: Option<(String, Backlog)>,
    /// The subscriber's queue length.
    capacity: u64,
}

impl Drop for Outbound {
    /// What is still suspect is told as it stands (before the bridge's
    /// last report).
    fn drop(&mut self) {
        if let Some((name, b)) = self.backlog.as_mut() {
            let (c, cap) = (&self.counters, self.capacity);
            b.flush(|x, y| c.overflowed(name, cap, x, y));
        }
    }
}

impl Outbound {
    /// Sends every pending local sample to the peers; how many it sent.
    pub(crate) fn drain(&mut self) -> usize {
        let mut sent = 0;
        // Read once a drain, and only for a hop's backlog.
        let mut now = None;
        loop {
            let bytes = match self.subscriber.receive() {
                Ok(Some(sample)) => {
                    if sample.header().node_id() == self.own {
                        continue;
                    }
                    let payload = payload_bytes(sample.payload());
                    if let (Some((name, b)), Some(seq)) =
                        (self.backlog.as_mut(), protocol::hop_seq(payload))
                    {
                        let (c, cap) = (&self.counters, self.capacity);
                        let now = *now.get_or_insert_with(rt::now_ns);
                        b.taken(seq, now, |x, y| c.overflowed(name, cap, x, y));
                    }
                    // SAFETY: header_size is this service's user header size,
                    // from the descriptor the subscriber was opened with.
                    let header =
                        unsafe { user_header_bytes(sample.user_header(), self.header_size) };
                    Frame { header, payload }.to_bytes()
                }
                Ok(None) => {
                    if let Some((name, b)) = self.backlog.as_mut() {
                        let (c, cap) = (&self.counters, self.capacity);
                        let now = now.unwrap_or_else(rt::now_ns);
                        b.empty(now, |x, y| c.overflowed(name, cap, x, y));
                    }
                    return sent;
                }
                Err(_) => {
                    self.counters.receive_errors.fetch_add(1, Ordering::Relaxed);
                    return sent;
                }
            };
            let stamp = self.stamp.next();
            if self
                .publisher
                .put(bytes)
                .attachment(&stamp[..])
                .wait()
                .is_err()
            {
                self.counters.failed_out.fetch_add(1, Ordering::Relaxed);
            }
            sent += 1;
        }
    }
}

/// The Zenoh key on which the frames of the local service `config` cross
/// (what another Zenoh client would have to publish on to reach it; the
/// garbage-peer test, `tests/bridge_garbage.rs`, does).
pub fn frame_key(
    config: &iceoryx2::service::static_config::StaticConfig,
) -> Result<String, BridgeError> {
    let description = ServiceDescription::try_from(config).map_err(|e| BridgeError::Crossing {
        service: config.name().to_string(),
        reason: e.to_string(),
    })?;
    key(&ServiceDescriptor::from(&description)).map(|k| k.to_string())
}

/// The Zenoh key of a service's frames: its hash and a fingerprint of its
/// types (FNV-1a of their JSON: the same on every host of one build).
pub(crate) fn key(d: &ServiceDescriptor) -> Result<OwnedKeyExpr, BridgeError> {
    let types = serde_json::to_vec(&d.types).map_err(|e| crossing_error(d, &e))?;
    let fp = fnv1a(&types);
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
///
/// All three matter only on Zenoh's default transport, which a bridge does
/// not use (`zconfig`: the low-latency transport has no queues, no
/// priorities and no drop: `put` writes to the socket, and waits while it
/// is full). The TLS losses of 2026-12-22 were not these queues: two Zenoh
/// sessions over TLS lost 2 % of 1 kHz frames each way with `Block` as with
/// `Drop`, none over TCP, none one way only; it was the TLS link itself
/// (third_party/zenoh-link-tls).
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
    let capacity = subscriber.buffer_size();
    let backlog =
        is_hop(d.name.as_str()).then(|| (d.name.as_str().to_string(), Backlog::new(capacity)));
    Ok((
        inbound,
        Outbound {
            subscriber,
            publisher: zpub,
            header_size: types_header_size(&d.types),
            own: *node.id(),
            counters: counters.clone(),
            stamp: Stamp::new(session),
            backlog,
            capacity: capacity as u64,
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

/// Why an inbound frame was not delivered.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Undelivered {
    /// Its size does not fit the service's types: nothing was copied.
    Malformed,
    /// No sample to loan, or the send failed.
    NoSample,
}

impl Inlet {
    /// Publishes one inbound frame into the local service, unless it does
    /// not fit the service's types or no sample could be loaned.
    fn deliver(&self, bytes: &[u8]) -> Result<(), Undelivered> {
        let types = &self.types;
        let frame = Frame::parse(bytes, types).map_err(|_| Undelivered::Malformed)?;
        let publisher = &self.publisher;
        let elements = match types.payload.variant {
            TypeVariant::FixedSize => 1,
            // `parse` checked the payload is whole elements of a non-zero size.
            TypeVariant::Dynamic => frame.payload.len() / types.payload.size.max(1),
        };
        // SAFETY: the publisher was created for the untyped payload marker
        // with this service's type details.
        let slot = unsafe { publisher.loan_custom_payload(elements) }
            .map_err(|_| Undelivered::NoSample)?;
        // SAFETY: `parse` checked the header is the service's user header
        // size and the payload whole elements; the loan holds that many.
        let sample = unsafe { initialize_sample(slot, frame.header, frame.payload) };
        sample.send().map(|_| ()).map_err(|_| Undelivered::NoSample)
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

    fn stamp(token: u64, n: u64) -> Vec<u8> {
        frame_stamp(token, n).to_vec()
    }

    #[test]
    fn gaps_count_each_senders_missing_frames_and_nothing_else() {
        let mut g = Gaps::default();
        // A sender first seen mid-stream: nothing was due here before.
        assert_eq!(g.observe(&stamp(7, 40)), 0);
        assert_eq!(g.observe(&stamp(7, 41)), 0);
        assert_eq!(g.observe(&stamp(7, 44)), 2);
        // Another sender on the key has its own counter.
        assert_eq!(g.observe(&stamp(9, 1)), 0);
        assert_eq!(g.observe(&stamp(9, 3)), 1);
        assert_eq!(g.observe(&stamp(7, 45)), 0);
        // Behind or again: counted as nothing, and the newest is kept.
        assert_eq!(g.observe(&stamp(7, 45)), 0);
        assert_eq!(g.observe(&stamp(7, 10)), 0);
        assert_eq!(g.observe(&stamp(7, 46)), 0);
        // Not a stamp (another Zenoh client's attachment).
        assert_eq!(g.observe(b"hello"), 0);
        assert_eq!(g.observe(&[]), 0);
    }

    #[test]
    fn a_stamp_counts_from_one_and_gaps_read_it() {
        let mut s = Stamp { token: 5, sent: 0 };
        let mut g = Gaps::default();
        let first = s.next();
        assert_eq!(first[..], stamp(5, 1)[..]);
        assert_eq!(g.observe(&first), 0);
        let _lost = s.next();
        assert_eq!(g.observe(&s.next()), 1);
    }

    #[test]
    fn the_oldest_senders_are_forgotten_beyond_the_bound() {
        let mut g = Gaps::default();
        for t in 0..(SENDERS_KEPT as u64 + 10) {
            assert_eq!(g.observe(&stamp(t, 1)), 0);
        }
        assert_eq!(g.last.len(), SENDERS_KEPT);
        // Token 0 was forgotten: seen again, it is a new sender.
        assert_eq!(g.observe(&stamp(0, 5)), 0);
    }

    #[test]
    fn lost_frames_are_taken_per_service_once() {
        let c = Counters::default();
        c.lost_of("ns/a").fetch_add(3, Ordering::Relaxed);
        c.lost_of("ns/a").fetch_add(1, Ordering::Relaxed);
        let _quiet = c.lost_of("ns/b");
        assert_eq!(c.take_lost(), vec![("ns/a".to_string(), 4)]);
        assert!(c.take_lost().is_empty());
    }
}
