//! The bridge process's loop.
//!
//! The loop propagates every `poll_us` (default 500 µs), both ways: a
//! local publish does not wake the link, and the wake-up the Zenoh carrier
//! gives for an inbound frame is only drained, not waited on (iceoryx2's
//! listener waits with a socket timeout the kernel rounds up to its tick,
//! 4 ms and more, far longer than the poll). A sample waits 250 µs on
//! average at each bridge before it moves on.
//!
//! Discovery (listing the local services, opening and closing bridges)
//! cannot run beside propagation (both need the link), and while it runs
//! inbound frames queue in the carrier's inbox, which holds 64 and drops the
//! rest (64 ms of commands at 1 kHz). It takes milliseconds when nothing
//! changed and far longer when it opens bridges, so it runs only when
//! something changed (checked every 100 ms: iceoryx2's service folder, the
//! peers, the peers' offers on Zenoh's liveliness key; after a change again
//! until one changes nothing) and otherwise once every 10 s.
//! The bridge beats `Ready` only once settled (no change seen for 200 ms)
//! and says `Starting` before each discovery after a change, so a starter
//! does not start a run into a discovery (`runtime::bridge_watch`).
//! Frames the inbox dropped are reported once a second; on a hop that
//! crosses the bridge they are what `telepass account` counts as lost in
//! transit.
//!
//! Status on stdout, one line each: the start (endpoints, and a plain
//! warning when the link is neither authenticated nor encrypted), every peer
//! that connects or goes, every service that starts or stops being carried,
//! and, while no peer is connected, every `status_interval_s` a line saying
//! what is being retried. Nothing hangs silently.

use std::collections::BTreeSet;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use iceoryx2::node::NodeView;
use iceoryx2::prelude::SemanticString;
use iceoryx2::prelude::{CallbackProgression, MessagingPattern, Node, NodeState, ServiceName, ipc};
use iceoryx2::service::Service;
use iceoryx2::service::service_hash::ServiceHash;
use iceoryx2_integrations_zenoh_link_carrier::ZenohCarrier;
use iceoryx2_link::Link;
use iceoryx2_link_tunnel::Tunnel;
use protocol::{ProcState, Role, ServiceQos, StatusSample, catalog::catalog};
use rt::signals;
use zenoh::Wait;

use crate::endpoint::Endpoint;
use crate::error::{BridgeError, one_line};
use crate::spec::BridgeSpec;

/// A discovery longer than this is reported: while it runs, inbound frames
/// queue in the carrier's inbox (64 frames, 64 ms of commands at 1 kHz).
const SLOW_DISCOVERY: Duration = Duration::from_millis(10);

/// Heartbeat period of the bridge on `status`.
const BEAT_EVERY: Duration = Duration::from_millis(100);

/// The bridge's iceoryx2 node is named this, then its pid.
const NODE_PREFIX: &str = "bridge_";

/// How often the loop checks whether discovery is due: the local service
/// folder changed, peers came or went, or a peer's offers changed.
const DISCOVER_CHECK: Duration = Duration::from_millis(100);
/// Discovery runs at least this often anyway (what the checks cannot see:
/// the last local user of a service leaving it to the bridge alone).
const DISCOVER_EVERY: Duration = Duration::from_secs(10);
/// Ready only this long after the last change a check saw (two checks):
/// processes that have just appeared make each bridge discover, and a
/// deployment started meanwhile would lose the frames queued beyond the
/// carrier's inbox while it does.
const SETTLE: Duration = Duration::from_millis(200);
/// The Zenoh carrier's liveliness key of every peer's offers.
const OFFERS_KEY: &str = "iox2/v1/offer/*/*/*";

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

/// One heartbeat of this bridge (`cycle`: the services it carries).
fn beat(
    p: &iceoryx2::port::publisher::Publisher<ipc::Service, StatusSample, ()>,
    state: ProcState,
    carried: u64,
) {
    protocol::publish(
        p,
        StatusSample {
            t_ns: rt::now_ns(),
            cycle: carried,
            pid: std::process::id(),
            role: Role::Bridge.to_wire(),
            state: state.to_wire(),
            flags: 0,
            missed_deadlines: 0,
            rejected: 0,
            run_id: 0,
        },
    );
}

/// iceoryx2's folder of service files (under the namespace's root path).
fn services_dir(namespace: &str) -> Result<PathBuf, BridgeError> {
    let config = protocol::ipc_config(namespace)?;
    let root = String::from_utf8_lossy(config.global.root_path().as_bytes()).into_owned();
    Ok(PathBuf::from(root).join("services"))
}

/// The names in `dir` of the services the bridge may carry (one of them
/// appears or goes: discovery is due). Other services of the namespace
/// (a process's `stats`, say) do not trigger a discovery: it would block
/// the loop during a run for nothing it carries.
fn folder_listing(dir: &std::path::Path, hashes: &[String]) -> Vec<std::ffi::OsString> {
    let mut names: Vec<_> = std::fs::read_dir(dir)
        .into_iter()
        .flatten()
        .flatten()
        .map(|e| e.file_name())
        .filter(|n| {
            let n = n.to_string_lossy();
            hashes.iter().any(|h| n.contains(h.as_str()))
        })
        .collect();
    names.sort();
    names
}

/// Runs the bridge until SIGINT/SIGTERM.
pub fn run(spec: &BridgeSpec) -> Result<(), BridgeError> {
    spec.check()?;
    crate::log::install();
    for sig in signals::install() {
        eprintln!("bridge: warning: could not install a {sig} handler");
    }
    let ns = spec.namespace.as_str();
    // Before Zenoh starts its threads: they inherit CPU and nice value.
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
    let iox_config = mirror_config(ns)?;
    let node = protocol::make_node(ns, &format!("{NODE_PREFIX}{}", std::process::id()))?;
    let session = zenoh::open(zconfig)
        .wait()
        .map_err(|e| BridgeError::Session(one_line(&e.to_string())))?;
    let carrier =
        ZenohCarrier::open(session.clone()).map_err(|e| BridgeError::Link(e.to_string()))?;
    let prefix = format!("{ns}/");
    let mut link = Link::new(node, Tunnel::new(carrier, &iox_config))
        .with_filter(move |name: &ServiceName| name.as_str().starts_with(&prefix));
    let listener = link
        .listener()
        .map_err(|e| BridgeError::Link(e.to_string()))?;
    // Heartbeats from a node of their own: the link does not pass on what
    // its own node publishes, and the far host must see them.
    let beat_node = protocol::make_node(ns, &format!("bridgebeat_{}", std::process::id()))?;
    let beats = protocol::open_publisher::<StatusSample>(
        &beat_node,
        ns,
        protocol::SERVICE_STATUS,
        &ServiceQos::STATUS,
    )?;
    let mut next_beat = Instant::now();
    let mut ready = false;

    let list = |e: &[Endpoint]| {
        if e.is_empty() {
            "-".to_string()
        } else {
            e.iter()
                .map(|e| e.text.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        }
    };
    say!(
        "bridge: namespace {ns} (iceoryx2 prefix {}): listening on {}; connecting to {}{}",
        protocol::namespace_prefix(ns)?,
        list(&spec.listen),
        list(&spec.connect),
        if cleaned.cleaned > 0 {
            format!("; removed {} dead node(s)", cleaned.cleaned)
        } else {
            String::new()
        }
    );
    match &spec.tls {
        Some(t) => say!(
            "bridge: mutual TLS: peers must present a certificate signed by {}",
            t.root_ca.display()
        ),
        None if spec.zenoh_config.is_some() => say!(
            "bridge: no [bridge] TLS files: the link is authenticated only if {} configures it",
            spec.zenoh_config
                .as_deref()
                .map_or(String::new(), |p| p.display().to_string())
        ),
        None => say!(
            "bridge: WARNING: the link is unauthenticated and unencrypted: anyone who reaches \
             these endpoints can read and inject samples; configure [bridge] tls_root_ca, \
             tls_cert and tls_key for mutual TLS"
        ),
    }

    // The services we may carry, by hash, to report what is bridged.
    let services: Vec<(ServiceHash, String)> = catalog(ns)?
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
        .collect();

    let poll = Duration::from_micros(spec.poll_us.max(1));
    let status_every = Duration::from_secs_f64(spec.status_interval_s.max(0.1));
    let began = Instant::now();
    let services_dir = services_dir(ns)?;
    let hashes: Vec<String> = services
        .iter()
        .map(|(h, _)| h.as_str().to_string())
        .collect();
    let mut listing = folder_listing(&services_dir, &hashes);
    // The peers' offers change (a service appears or goes on the far host):
    // the carrier's own liveliness key, watched here to know when to discover.
    let offers_changed = Arc::new(AtomicBool::new(true));
    let _offers = {
        let flag = offers_changed.clone();
        session
            .liveliness()
            .declare_subscriber(OFFERS_KEY)
            .callback(move |_| flag.store(true, Ordering::Relaxed))
            .wait()
            .map_err(|e| BridgeError::Session(one_line(&e.to_string())))?
    };
    let mut next_discover = began;
    let mut next_check = began;
    let mut again = true;
    let mut last_change = began;
    let mut reason = "start";
    // TELEPASS_BRIDGE_TRACE=1: one line per discovery, with its reason and
    // CLOCK_MONOTONIC time (to hold against a run's start_at_ns).
    let trace = std::env::var_os("TELEPASS_BRIDGE_TRACE").is_some();
    let mut next_drop_report = began + Duration::from_secs(1);
    let mut next_status = began + status_every;
    let mut peers: BTreeSet<String> = BTreeSet::new();
    let mut carried: BTreeSet<String> = BTreeSet::new();
    let (mut discover_failed, mut propagate_failed) = (false, false);
    let mut slowest_discover = Duration::ZERO;
    while !signals::stop_requested() {
        // Not `listener.timed_wait(poll)`: its socket receive timeout is
        // rounded up to the kernel's tick (4 ms at HZ=250, measured 4-8 ms
        // with strace), which made every crossing wait a tick or two. The
        // wake-ups are drained without blocking and the loop sleeps on a
        // high-resolution timer instead, so inbound frames and local
        // samples alike wait at most `poll_us`.
        let _ = listener.try_wait(|_| {});
        std::thread::sleep(poll);
        let now = Instant::now();
        if now >= next_check {
            next_check = now + DISCOVER_CHECK;
            let l = folder_listing(&services_dir, &hashes);
            let now_peers: BTreeSet<String> = session
                .info()
                .peers_zid()
                .wait()
                .map(|z| z.to_string())
                .collect();
            let why = if l != listing {
                "local services"
            } else if now_peers != peers {
                "peers"
            } else if offers_changed.swap(false, Ordering::Relaxed) {
                "peer offers"
            } else if again {
                "confirm"
            } else {
                ""
            };
            let changed = !why.is_empty();
            if changed {
                reason = why;
            }
            listing = l;
            for p in now_peers.difference(&peers) {
                say!("bridge: peer {p} connected ({} peer(s))", now_peers.len());
            }
            for p in peers.difference(&now_peers) {
                say!("bridge: peer {p} gone ({} peer(s))", now_peers.len());
                next_status = now + status_every;
            }
            peers = now_peers;
            if changed {
                next_discover = now;
                last_change = now;
            }
        }
        if now >= next_discover {
            next_discover = now + DISCOVER_EVERY;
            if ready && reason != "periodic" {
                // Said before the discovery blocks the loop: the beat crosses
                // with the first propagation after it, so a starter on the far
                // host waits instead of starting into the discovery.
                ready = false;
                say!("bridge: settling: discovering after a change ({reason})");
                beat(&beats, ProcState::Starting, carried.len() as u64);
            }
            let t0 = Instant::now();
            let discovered = link.discover();
            let took = t0.elapsed();
            if trace {
                eprintln!(
                    "bridge: trace: discovery ({reason}) at {} ns took {:.1} ms",
                    rt::now_ns(),
                    took.as_secs_f64() * 1e3
                );
            }
            reason = "periodic";
            if took > slowest_discover {
                slowest_discover = took;
                if took > SLOW_DISCOVERY {
                    eprintln!(
                        "bridge: note: discovery took {:.1} ms (inbound frames wait meanwhile)",
                        took.as_secs_f64() * 1e3
                    );
                }
            }
            match discovered {
                Ok(()) => discover_failed = false,
                Err(e) if !discover_failed => {
                    discover_failed = true;
                    eprintln!("bridge: warning: discovery failed ({e}); retrying");
                }
                Err(_) => {}
            }
            let now_carried: BTreeSet<String> = services
                .iter()
                .filter(|(h, _)| link.bridges().contains(h))
                .map(|(_, n)| n.clone())
                .collect();
            // Until a discovery changes nothing, run the next at the next check.
            again = now_carried != carried || discovered.is_err();
            if again {
                last_change = Instant::now();
            }
            for s in now_carried.difference(&carried) {
                say!("bridge: carrying {s}");
            }
            for s in carried.difference(&now_carried) {
                say!("bridge: no longer carrying {s}");
            }
            carried = now_carried;
        }
        match link.propagate() {
            Ok(()) => propagate_failed = false,
            Err(e) if !propagate_failed => {
                propagate_failed = true;
                eprintln!("bridge: warning: propagation failed ({e}); retrying");
            }
            Err(_) => {}
        }
        if now >= next_beat {
            next_beat = now + BEAT_EVERY;
            // Ready once settled too: a discovery still due would hold up the
            // first samples of a run started on this word.
            let all = spec.required.iter().all(|s| carried.contains(s))
                && !peers.is_empty()
                && !again
                && now.duration_since(last_change) >= SETTLE;
            if all != ready {
                ready = all;
                if ready {
                    say!("bridge: ready: carrying every service this deployment needs");
                } else {
                    say!("bridge: not ready: a peer or a service is missing");
                }
            }
            let state = if ready {
                ProcState::Ready
            } else {
                ProcState::Starting
            };
            beat(&beats, state, carried.len() as u64);
        }
        if now >= next_drop_report {
            next_drop_report = now + Duration::from_secs(1);
            let dropped = crate::log::INBOX_DROPS.swap(0, std::sync::atomic::Ordering::Relaxed);
            if dropped > 0 {
                eprintln!(
                    "bridge: {dropped} inbound frame(s) dropped in the last second: the carrier's \
                     inbox (64 frames) was full while this bridge was busy"
                );
            }
        }
        if peers.is_empty() && now >= next_status {
            next_status = now + status_every;
            let waiting = if spec.connect.is_empty() {
                format!("waiting for a peer on {}", list(&spec.listen))
            } else {
                format!("retrying {}", list(&spec.connect))
            };
            say!(
                "bridge: no peer connected ({waiting}; {:.0} s so far)",
                began.elapsed().as_secs_f64()
            );
        }
    }
    say!("bridge: stopping on signal {}", signals::last_signal());
    beat(&beats, ProcState::Done, carried.len() as u64);
    drop(beats);
    drop(beat_node);
    drop(listener);
    drop(link);
    let _ = session.close().wait();
    // The last node of the namespace on this host removes what iceoryx2 left.
    if let Err(e) = protocol::cleanup_namespace(ns) {
        eprintln!("bridge: warning: namespace cleanup: {e}");
    }
    Ok(())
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
