//! What the bridge says: its start lines on stdout, its heartbeats on the
//! namespace's `status` service, and the once-a-second reports of frames
//! it could not carry on stderr.

use std::sync::atomic::Ordering;

use iceoryx2::port::publisher::Publisher;
use iceoryx2::prelude::ipc;
use protocol::{ProcState, Role, StatusSample};

use crate::crossing::Counters;
use crate::endpoint::Endpoint;
use crate::spec::BridgeSpec;

/// The endpoints as one list, `-` for none.
pub(crate) fn list(e: &[Endpoint]) -> String {
    if e.is_empty() {
        "-".to_string()
    } else {
        e.iter()
            .map(|e| e.text.as_str())
            .collect::<Vec<_>>()
            .join(", ")
    }
}

/// The start lines: namespace, endpoints, dead nodes removed, and the TLS
/// setting (a plain warning when the link is neither authenticated nor
/// encrypted).
pub(crate) fn start(spec: &BridgeSpec, prefix: &str, cleaned: usize) {
    say!(
        "bridge: namespace {} (iceoryx2 prefix {prefix}): listening on {}; connecting to {}{}",
        spec.namespace,
        list(&spec.listen),
        list(&spec.connect),
        if cleaned > 0 {
            format!("; removed {cleaned} dead node(s)")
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
}

/// One heartbeat of this bridge (`cycle`: the services it carries).
pub(crate) fn beat(p: &Publisher<ipc::Service, StatusSample, ()>, state: ProcState, carried: u64) {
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

/// The frames lost in the last second, one line per kind (and per service
/// for those lost between the bridges): on a hop that crosses, these are
/// what `telepass account` counts as lost in transit, said where they
/// happened.
pub(crate) fn losses(c: &Counters) {
    let dropped = c.dropped_in.swap(0, Ordering::Relaxed)
        + crate::log::INBOX_DROPS.swap(0, Ordering::Relaxed);
    if dropped > 0 {
        eprintln!(
            "bridge: {dropped} inbound frame(s) dropped in the last second: no local port or sample to \
             put them in (or, on an event service, the carrier's inbox was full)"
        );
    }
    let malformed = c.malformed_in.swap(0, Ordering::Relaxed);
    if malformed > 0 {
        eprintln!(
            "bridge: {malformed} malformed inbound frame(s) rejected in the last second: their \
             size does not fit the service's types"
        );
    }
    let refused = c.failed_out.swap(0, Ordering::Relaxed);
    if refused > 0 {
        eprintln!("bridge: {refused} outbound frame(s) refused by Zenoh in the last second");
    }
    for (service, lost) in c.take_lost() {
        eprintln!(
            "bridge: {lost} frame(s) of {service} lost between the bridges in the last second: \
             gaps in the peer's frame counter"
        );
    }
    for (service, o) in c.take_overflowed() {
        let n: u64 = o.ranges.iter().map(|(a, b)| b - a + 1).sum();
        let seqs: Vec<String> = o.ranges.iter().map(|(a, b)| format!("{a}..{b}")).collect();
        eprintln!(
            "bridge: up to {n} sample(s) of {service} lost in this bridge's backlog, settled in the \
             last second: seqs {} (its queue of {} overflowed while the data path waited; \
             those its publisher never sent are among them)",
            seqs.join(", "),
            o.capacity
        );
    }
    let failed = c.receive_errors.swap(0, Ordering::Relaxed);
    if failed > 0 {
        eprintln!("bridge: {failed} local receive(s) failed in the last second");
    }
}
