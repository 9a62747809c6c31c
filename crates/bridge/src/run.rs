//! The bridge process: three threads, none of which waits for another on
//! the data path.
//!
//! - Inbound frames are published into the local service from inside the
//!   Zenoh subscriber's callback, on Zenoh's receive thread, the moment
//!   they arrive ([`crate::crossing`]): no inbox, no loop to wait for.
//! - The data path's thread ([`crate::datapath`]) sleeps in `ppoll` on the
//!   wake services of the crossing services (a telepass publisher notifies
//!   its hop's wake after each sample, `runtime::iox::Wake`) and on an
//!   eventfd, with a precise timeout (iceoryx2's own timed wait rounds to
//!   the kernel tick), and sends what every crossing holds when woken. It
//!   polls only for publishers that do not notify, from `poll_us` up to
//!   20 ms while it finds nothing, so an idle bridge sleeps.
//! - The discovery thread ([`crate::discovery`]) owns iceoryx2's link and
//!   runs its discovery when this thread asks; the link bridges with stub
//!   channels ([`crate::carrier`]) and the discovery thread opens a
//!   crossing for each bridged service. A discovery (15–170 ms) thus never
//!   holds a crossing, and a process appearing or leaving stalls no other
//!   hop.
//!
//! This thread checks every 100 ms whether discovery is due (iceoryx2's
//! service folder, the peers, the peers' offers on Zenoh's liveliness
//! key; after a discovery that changed what is carried, again until one
//! changes nothing; otherwise every 10 s), beats on `status` every 100 ms
//! (`Ready` once every required service is carried, a peer is connected
//! and nothing changed for 200 ms), reports lost frames once a second, and
//! says on stdout, one line each: the start (endpoints, and a plain warning
//! when the link is neither authenticated nor encrypted), every peer that
//! connects or goes, every service that starts or stops being carried,
//! and, while no peer is connected, every `status_interval_s` a line saying
//! what is being retried. Nothing hangs silently.

use std::collections::BTreeSet;
use std::sync::Arc;
use std::sync::mpsc::RecvTimeoutError;
use std::time::{Duration, Instant};

use iceoryx2::node::NodeView;
use iceoryx2::prelude::{CallbackProgression, MessagingPattern, Node, NodeState, ServiceName, ipc};
use iceoryx2::service::Service;
use iceoryx2::service::service_hash::ServiceHash;
use protocol::{ProcState, ServiceQos, StatusSample, catalog::catalog};
use rt::signals;
use zenoh::Wait;

use crate::changes::Changes;
use crate::crossing::Counters;
use crate::datapath::DataPath;
use crate::discovery::{Discovery, Outcome, Setup};
use crate::error::{BridgeError, one_line};
use crate::spec::BridgeSpec;
use crate::status;

/// Heartbeat period of the bridge on `status`.
const BEAT_EVERY: Duration = Duration::from_millis(100);

/// The bridge's iceoryx2 node is named this, then its pid.
const NODE_PREFIX: &str = "bridge_";

/// How often the loop checks whether discovery is due.
const DISCOVER_CHECK: Duration = Duration::from_millis(100);
/// Discovery runs at least this often anyway (what the checks cannot see:
/// the last local user of a service leaving it to the bridge alone).
const DISCOVER_EVERY: Duration = Duration::from_secs(10);
/// After this bridge was stalled for a lease or longer, how long it takes
/// no peer from Zenoh: its own session needs a moment after the resume to
/// close the transports the peers have given up on (their lease timers fire
/// at once, their peers' close messages wait in the sockets), and until
/// then Zenoh still lists those peers.
const AFTER_STALL: Duration = Duration::from_millis(300);
/// Ready only this long after the last change a check saw (two checks):
/// processes that have just appeared make each bridge discover, and the
/// services they bring are carried only after that.
const SETTLE: Duration = Duration::from_millis(200);

/// The services the link may mirror are created with these defaults: at
/// least what any telepass process asks of a service (buffer, history,
/// ports), so a process that opens a mirror the bridge created first gets
/// the service it would have created itself.
fn mirror_config(namespace: &str) -> Result<iceoryx2::config::Config, BridgeError> {
    let mut config = protocol::ipc_config(namespace)?;
    let ps = &mut config.defaults.publish_subscribe;
    for q in [ServiceQos::DATA, ServiceQos::STATUS, ServiceQos::CONTROL] {
        ps.max_subscribers = ps.max_subscribers.max(q.max_subscribers);
        ps.max_publishers = ps.max_publishers.max(q.max_publishers);
        ps.max_nodes = ps.max_nodes.max(q.max_nodes);
        ps.subscriber_max_buffer_size = ps.subscriber_max_buffer_size.max(q.buffer_size);
        ps.publisher_history_size = ps.publisher_history_size.max(q.history_size);
    }
    ps.enable_safe_overflow = true;
    Ok(config)
}

/// The name of a live bridge node of `namespace` on this host, if any.
fn other_bridge(namespace: &str) -> Result<Option<String>, BridgeError> {
    let config = protocol::ipc_config(namespace)?;
    let mut found = None;
    Node::<ipc::Service>::list(&config, |state| {
        if let NodeState::Alive(view) = state
            && let Some(d) = view.details().as_ref()
            && d.name().as_str().starts_with(NODE_PREFIX)
        {
            found = Some(d.name().as_str().to_string());
        }
        CallbackProgression::Continue
    })
    .map_err(protocol::ProtocolError::NodeList)?;
    Ok(found)
}

/// Core and nice value, before any thread starts: Zenoh's and ours inherit
/// them.
fn apply_placement(spec: &BridgeSpec) {
    let got = rt::apply(&rt::RtRequest {
        core: spec.core,
        priority: None,
        mlockall: false,
        prefault_stack_kib: 0,
    });
    for what in &got.not_applied {
        eprintln!("bridge: warning: not applied: {what}");
    }
    // SAFETY: setpriority takes plain integers; on Linux it sets the calling
    // thread's nice value, which threads created later inherit.
    if unsafe { libc::setpriority(libc::PRIO_PROCESS, 0, spec.nice) } != 0 {
        eprintln!(
            "bridge: warning: not applied: nice {}: {}",
            spec.nice,
            std::io::Error::last_os_error()
        );
    }
}

/// Runs the bridge until SIGINT/SIGTERM.
pub fn run(spec: &BridgeSpec) -> Result<(), BridgeError> {
    spec.check()?;
    crate::log::install();
    for sig in signals::install() {
        eprintln!("bridge: warning: could not install a {sig} handler");
    }
    let ns = spec.namespace.as_str();
    apply_placement(spec);
    let zconfig = crate::zconfig::build(
        spec.zenoh_config.as_deref(),
        &spec.listen,
        &spec.connect,
        spec.tls.as_ref(),
    )?;
    // A bridge killed before may have left its node behind.
    let cleaned = protocol::cleanup_dead_nodes(ns)?;
    // Two bridges of one namespace on one host would hand each other's
    // publications back and forth without end.
    if let Some(name) = other_bridge(ns)? {
        return Err(BridgeError::AlreadyBridged {
            namespace: ns.to_string(),
            node: name,
        });
    }
    let session = zenoh::open(zconfig)
        .wait()
        .map_err(|e| BridgeError::Session(one_line(&e.to_string())))?;
    let carried = carry(spec, &session, cleaned.cleaned);
    let _ = session.close().wait();
    // The last node of the namespace on this host removes what iceoryx2 left.
    if let Err(e) = protocol::cleanup_namespace(ns) {
        eprintln!("bridge: warning: namespace cleanup: {e}");
    }
    carried
}

/// The services the bridge may carry, by hash, to report what is carried.
fn catalog_services(namespace: &str) -> Result<Vec<(ServiceHash, String)>, BridgeError> {
    Ok(catalog(namespace)?
        .services
        .into_iter()
        .filter_map(|s| {
            let name = ServiceName::new(&s.name).ok()?;
            let hash = ServiceHash::new::<<ipc::Service as Service>::ServiceNameHasher>(
                &name,
                MessagingPattern::PublishSubscribe,
            );
            Some((hash, s.name))
        })
        .collect())
}

/// The threads, then this one's loop until a signal; stops them in order
/// (the data path sends the last heartbeat, then the link closes).
fn carry(spec: &BridgeSpec, session: &zenoh::Session, cleaned: usize) -> Result<(), BridgeError> {
    let ns = spec.namespace.as_str();
    let counters = Arc::new(Counters::default());
    // TELEPASS_BRIDGE_TRACE=1: a line per discovery (its reason and
    // CLOCK_MONOTONIC time, to hold against a run's start_at_ns) and one a
    // second from the data path.
    let trace = std::env::var_os("TELEPASS_BRIDGE_TRACE").is_some();
    let data = DataPath::spawn(Duration::from_micros(spec.poll_us.max(1)), trace)?;
    let discovery = Discovery::spawn(Setup {
        namespace: ns.to_string(),
        node_name: format!("{NODE_PREFIX}{}", std::process::id()),
        session: session.clone(),
        mirror_config: mirror_config(ns)?,
        wake: spec.required.clone(),
        data: data.handle(),
        counters: counters.clone(),
        trace,
    })?;
    // Heartbeats from a node of their own: the data path does not pass on
    // what the link's node publishes, and the far host must see them.
    let beat_node = protocol::make_node(ns, &format!("bridgebeat_{}", std::process::id()))?;
    let beats = protocol::open_publisher::<StatusSample>(
        &beat_node,
        ns,
        protocol::SERVICE_STATUS,
        &ServiceQos::STATUS,
    )?;
    status::start(spec, &protocol::namespace_prefix(ns)?, cleaned);
    let services = catalog_services(ns)?;
    let hashes = services
        .iter()
        .map(|(h, _)| h.as_str().to_string())
        .collect();
    let mut looped = Loop {
        spec,
        names: services.into_iter().map(|(_, n)| n).collect(),
        changes: Changes::watch(ns, session, hashes)?,
        began: Instant::now(),
        carried: BTreeSet::new(),
        ready: false,
        again: true,
        in_flight: false,
        due: Some("start"),
        discover_failed: false,
    };
    looped.run(session, &discovery, &beats, &data, &counters)?;
    say!("bridge: stopping on signal {}", signals::last_signal());
    status::beat(&beats, ProcState::Done, looped.carried.len() as u64);
    data.stop();
    discovery.stop();
    // What the last second counted, now that no frame comes in any more.
    status::losses(&counters);
    drop(beats);
    drop(beat_node);
    Ok(())
}

/// This thread's state between checks.
struct Loop<'a> {
    spec: &'a BridgeSpec,
    /// The names of the services the bridge may carry (the catalog).
    names: BTreeSet<String>,
    changes: Changes,
    began: Instant,
    carried: BTreeSet<String>,
    ready: bool,
    /// The last discovery changed what is carried (or failed): another
    /// one at the next check.
    again: bool,
    in_flight: bool,
    /// A discovery to ask for, and why.
    due: Option<&'static str>,
    discover_failed: bool,
}

impl Loop<'_> {
    fn run(
        &mut self,
        session: &zenoh::Session,
        discovery: &Discovery,
        beats: &iceoryx2::port::publisher::Publisher<ipc::Service, StatusSample, ()>,
        data: &DataPath,
        counters: &Counters,
    ) -> Result<(), BridgeError> {
        let spec = self.spec;
        let status_every = Duration::from_secs_f64(spec.status_interval_s.max(0.1));
        let began = self.began;
        let (mut next_check, mut next_beat) = (began, began);
        let mut next_discover = began + DISCOVER_EVERY;
        let mut next_losses = began + Duration::from_secs(1);
        let mut next_status = began + status_every;
        let mut last_change = began;
        // Since when no peer has been connected: the start, or the last
        // peer's going.
        let mut alone_since = began;
        let mut awake_at = began;
        // Until when, after a stall, the peers Zenoh lists are not believed.
        let mut stalled_until: Option<Instant> = None;
        while !signals::stop_requested() {
            let wake_at = next_check.min(next_beat).min(next_losses);
            match discovery
                .outcomes
                .recv_timeout(wake_at.saturating_duration_since(Instant::now()))
            {
                Ok(o) => {
                    if self.outcome(o) {
                        last_change = Instant::now();
                    }
                }
                Err(RecvTimeoutError::Timeout) => {}
                Err(RecvTimeoutError::Disconnected) => {
                    return Err(BridgeError::Thread("the discovery thread ended".into()));
                }
            }
            let now = Instant::now();
            // The loop never sleeps more than DISCOVER_CHECK: a long gap
            // since the last wake means this process was stopped (or
            // starved), and Zenoh, stalled too, may still list peers that
            // have dropped this bridge meanwhile. Handled before any
            // heartbeat goes out with what was true before the stall: half
            // a lease, and the peers are not believed until Zenoh has had
            // AFTER_STALL to catch up; a whole lease (no word from here for
            // that long), and they have certainly dropped this bridge.
            let stalled = now.duration_since(awake_at);
            awake_at = now;
            if stalled >= crate::zconfig::LEASE / 2 {
                say!(
                    "bridge: stalled for {:.1} s (the lease is {} s): checking the peers again",
                    stalled.as_secs_f64(),
                    crate::zconfig::LEASE.as_secs()
                );
                if stalled >= crate::zconfig::LEASE {
                    for p in std::mem::take(&mut self.changes.peers) {
                        say!("bridge: peer {p} gone (0 peer(s)): it has dropped this bridge");
                    }
                    alone_since = now;
                    next_status = now + status_every;
                }
                last_change = now;
                stalled_until = Some(now + AFTER_STALL);
            }
            if stalled_until.is_some_and(|t| now < t) {
                next_check = now + DISCOVER_CHECK;
            } else if now >= next_check {
                stalled_until = None;
                next_check = now + DISCOVER_CHECK;
                let check = self.changes.check(session);
                let peers = self.changes.peers.len();
                for p in &check.came {
                    say!("bridge: peer {p} connected ({peers} peer(s))");
                }
                for p in &check.gone {
                    say!("bridge: peer {p} gone ({peers} peer(s))");
                    next_status = now + status_every;
                    if peers == 0 {
                        alone_since = now;
                    }
                }
                if let Some(why) = check.why {
                    self.due = Some(why);
                    last_change = now;
                } else if self.again && !self.in_flight {
                    self.due.get_or_insert("confirm");
                }
            }
            if now >= next_discover && self.due.is_none() {
                self.due = Some("periodic");
            }
            if !self.in_flight
                && let Some(reason) = self.due.take()
            {
                discovery.request(reason);
                self.in_flight = true;
                next_discover = now + DISCOVER_EVERY;
            }
            if now >= next_beat {
                next_beat = now + BEAT_EVERY;
                // Not ready while the peers are not believed (after a stall).
                let settled = now.duration_since(last_change) >= SETTLE && stalled_until.is_none();
                self.beat(beats, settled);
                // Sent now, not at the data path's next poll.
                data.ring();
            }
            if now >= next_losses {
                next_losses = now + Duration::from_secs(1);
                status::losses(counters);
            }
            if self.changes.peers.is_empty() && now >= next_status {
                next_status = now + status_every;
                let waiting = if spec.connect.is_empty() {
                    format!("waiting for a peer on {}", status::list(&spec.listen))
                } else {
                    format!("retrying {}", status::list(&spec.connect))
                };
                say!(
                    "bridge: no peer connected ({waiting}; {:.0} s so far)",
                    now.duration_since(alone_since).as_secs_f64()
                );
            }
        }
        Ok(())
    }

    /// Takes in what a discovery left; true if what is carried changed.
    fn outcome(&mut self, o: Outcome) -> bool {
        if o.reason != "retry" {
            self.in_flight = false;
        }
        match &o.error {
            None => self.discover_failed = false,
            Some(e) if !self.discover_failed => {
                self.discover_failed = true;
                eprintln!("bridge: warning: discovery failed ({e}); retrying");
            }
            Some(_) => {}
        }
        for f in &o.failures {
            eprintln!("bridge: warning: {f}; retrying");
        }
        let now: BTreeSet<String> = o.carried.intersection(&self.names).cloned().collect();
        for s in now.difference(&self.carried) {
            say!("bridge: carrying {s}");
        }
        for s in self.carried.difference(&now) {
            say!("bridge: no longer carrying {s}");
        }
        // Until a discovery changes nothing, run the next at the next check.
        let changed = now != self.carried || o.error.is_some();
        if o.reason == "retry" {
            self.again |= changed;
        } else {
            self.again = changed;
        }
        self.carried = now;
        changed
    }

    /// A heartbeat: `Ready` once every required service is carried, a peer
    /// is connected and nothing changed lately (`settled`).
    fn beat(
        &mut self,
        beats: &iceoryx2::port::publisher::Publisher<ipc::Service, StatusSample, ()>,
        settled: bool,
    ) {
        let all = self.spec.required.iter().all(|s| self.carried.contains(s))
            && !self.changes.peers.is_empty()
            && !self.again
            && settled;
        if all != self.ready {
            self.ready = all;
            if all {
                say!("bridge: ready: carrying every service this deployment needs");
            } else {
                say!("bridge: not ready: a peer or a service is missing");
            }
        }
        let state = if self.ready {
            ProcState::Ready
        } else {
            ProcState::Starting
        };
        status::beat(beats, state, self.carried.len() as u64);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mirrors_satisfy_every_telepass_service() {
        let c = mirror_config("t").unwrap();
        let ps = &c.defaults.publish_subscribe;
        for q in [ServiceQos::DATA, ServiceQos::STATUS, ServiceQos::CONTROL] {
            assert!(ps.subscriber_max_buffer_size >= q.buffer_size);
            assert!(ps.publisher_history_size >= q.history_size);
            assert!(ps.max_publishers >= q.max_publishers);
            assert!(ps.max_subscribers >= q.max_subscribers);
        }
        assert!(ps.enable_safe_overflow);
    }
}
