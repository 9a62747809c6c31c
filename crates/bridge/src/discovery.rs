//! The discovery thread: it owns iceoryx2's link and runs its discovery
//! when the bridge asks (something changed, or every 10 s), off the data
//! path: a discovery takes tens to hundreds of milliseconds (it lists
//! every local service, opens and closes bridges, declares offers) and
//! every crossing goes on meanwhile.
//!
//! After each discovery it opens a crossing ([`crate::crossing`]) for each
//! publish-subscribe service the link now bridges and closes those it no
//! longer does, hands the outbound halves to the data path and tells the
//! bridge what is carried ([`Outcome`]). Between requests it calls the
//! link's `propagate` every 100 ms: that drains the link's own (idle)
//! ports and moves event services, which keep the carrier's channels.

use std::collections::{BTreeMap, BTreeSet};
use std::sync::Arc;
use std::sync::mpsc::{Receiver, RecvTimeoutError, Sender, channel};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use iceoryx2::prelude::{NodeBuilder, NodeName, ServiceName, SignalHandlingMode};
use iceoryx2::service::service_hash::ServiceHash;
use iceoryx2_integrations_zenoh_link_carrier::ZenohCarrier;
use iceoryx2_link::Link;
use iceoryx2_link_backend::service_description::ServiceDescriptor;
use iceoryx2_link_tunnel::Tunnel;

use crate::carrier::{Shared, SplitCarrier};
use crate::crossing::{self, Counters, Inbound, S};
use crate::datapath::{Command, Handle};
use crate::error::BridgeError;

/// How often the link's own ports are drained between discoveries.
const TICK: Duration = Duration::from_millis(100);
/// How often a crossing that failed to open is tried again.
const RETRY: Duration = Duration::from_secs(1);

/// What the discovery thread needs.
pub(crate) struct Setup {
    pub namespace: String,
    /// The link's node is named this (another bridge finds it by it).
    pub node_name: String,
    pub session: zenoh::Session,
    /// The defaults mirrors are created with.
    pub mirror_config: iceoryx2::config::Config,
    /// Services whose publishers may wake the data path (full names).
    pub wake: Vec<String>,
    pub data: Handle,
    pub counters: Arc<Counters>,
    /// One stderr line per discovery (`TELEPASS_BRIDGE_TRACE`).
    pub trace: bool,
}

enum Request {
    Discover(&'static str),
    Stop,
}

/// What a discovery (or a crossing opened on a retry) left.
#[derive(Debug)]
pub(crate) struct Outcome {
    /// What it was for ("retry": no discovery, a crossing opened late).
    pub reason: &'static str,
    /// The link's discovery failed (it is tried again).
    pub error: Option<String>,
    /// Crossings that failed to open, each said once until it opens.
    pub failures: Vec<String>,
    /// The full names of the services carried now.
    pub carried: BTreeSet<String>,
}

/// The running discovery thread.
pub(crate) struct Discovery {
    thread: Option<JoinHandle<()>>,
    requests: Sender<Request>,
    pub outcomes: Receiver<Outcome>,
}

impl Discovery {
    /// Starts the thread once the link is open (its errors are the bridge's).
    pub(crate) fn spawn(setup: Setup) -> Result<Self, BridgeError> {
        let (requests, rx) = channel();
        let (tx, outcomes) = channel();
        let (opened_tx, opened) = channel();
        let thread = std::thread::Builder::new()
            .name("bridge-discovery".into())
            .spawn(move || match Discoverer::open(setup) {
                Ok(mut d) => {
                    let _ = opened_tx.send(Ok(()));
                    d.run(&rx, &tx);
                }
                Err(e) => {
                    let _ = opened_tx.send(Err(e));
                }
            })
            .map_err(|e| BridgeError::Thread(e.to_string()))?;
        let started = opened
            .recv()
            .unwrap_or_else(|_| Err(BridgeError::Thread("discovery ended at start".into())));
        let d = Self {
            thread: Some(thread),
            requests,
            outcomes,
        };
        started.map(|()| d)
    }

    /// Asks for a discovery; its [`Outcome`] comes on `outcomes`.
    pub(crate) fn request(&self, reason: &'static str) {
        let _ = self.requests.send(Request::Discover(reason));
    }

    /// Closes every crossing and the link.
    pub(crate) fn stop(self) {
        drop(self);
    }
}

impl Drop for Discovery {
    fn drop(&mut self) {
        let _ = self.requests.send(Request::Stop);
        if let Some(t) = self.thread.take()
            && t.join().is_err()
        {
            eprintln!("bridge: warning: the discovery thread panicked");
        }
    }
}

/// One open crossing, as the discovery thread keeps it.
struct Open {
    /// What it was opened for: a bridge the link reopens (a peer's offer
    /// changed) under the same descriptor keeps its crossing, with no gap.
    descriptor: ServiceDescriptor,
    name: String,
    inbound: Inbound,
}

struct Discoverer {
    link: Link<S, Tunnel<SplitCarrier>>,
    registry: Shared,
    session: zenoh::Session,
    open: BTreeMap<ServiceHash, Open>,
    data: Handle,
    counters: Arc<Counters>,
    trace: bool,
    /// Crossings whose failure was said (once each, until they open).
    said: BTreeSet<String>,
    propagate_failed: bool,
}

impl Discoverer {
    fn open(s: Setup) -> Result<Self, BridgeError> {
        let config = protocol::ipc_config(&s.namespace)?;
        let name = NodeName::new(&s.node_name).map_err(|source| {
            protocol::ProtocolError::InvalidNodeName {
                name: s.node_name.clone(),
                source,
            }
        })?;
        // Thread-safe: the data path and Zenoh's threads use ports of it.
        let node = NodeBuilder::new()
            .name(&name)
            .config(&config)
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<S>()
            .map_err(protocol::ProtocolError::NodeCreation)?;
        let carrier =
            ZenohCarrier::open(s.session.clone()).map_err(|e| BridgeError::Link(e.to_string()))?;
        let registry = Shared::default();
        let prefix = format!("{}/", s.namespace);
        let link = Link::new(
            node,
            Tunnel::new(
                SplitCarrier::new(carrier, registry.clone()),
                &s.mirror_config,
            ),
        )
        .with_filter(move |name: &ServiceName| {
            name.as_str().starts_with(&prefix) && !protocol::stays_on_host(name.as_str())
        });
        let listeners = crate::wake::listeners(link.node(), &s.wake)?;
        s.data.send(Command::Listen(listeners));
        Ok(Self {
            link,
            registry,
            session: s.session,
            open: BTreeMap::new(),
            data: s.data,
            counters: s.counters,
            trace: s.trace,
            said: BTreeSet::new(),
            propagate_failed: false,
        })
    }

    fn run(&mut self, requests: &Receiver<Request>, outcomes: &Sender<Outcome>) {
        let mut next_retry = Instant::now();
        loop {
            let outcome = match requests.recv_timeout(TICK) {
                Ok(Request::Discover(reason)) => Some(self.discover(reason)),
                Ok(Request::Stop) | Err(RecvTimeoutError::Disconnected) => return,
                Err(RecvTimeoutError::Timeout) => None,
            };
            let outcome = outcome.or_else(|| {
                // A crossing that failed to open (its service not there
                // yet, say): tried again without waiting for a change.
                let missing = self.registry.borrow().open.len() > self.open.len();
                (missing && Instant::now() >= next_retry).then(|| {
                    next_retry = Instant::now() + RETRY;
                    let before = self.open.len();
                    let failures = self.reconcile();
                    (self.open.len() != before).then(|| self.outcome("retry", None, failures))
                })?
            });
            if let Some(o) = outcome
                && outcomes.send(o).is_err()
            {
                return;
            }
            self.tend();
            self.propagate();
        }
    }

    fn discover(&mut self, reason: &'static str) -> Outcome {
        let t0 = Instant::now();
        let discovered = self.link.discover();
        let took = t0.elapsed();
        if self.trace {
            eprintln!(
                "bridge: trace: discovery ({reason}) at {} ns took {:.1} ms",
                rt::now_ns(),
                took.as_secs_f64() * 1e3
            );
        }
        let t1 = Instant::now();
        let failures = self.reconcile();
        if self.trace {
            eprintln!(
                "bridge: trace: crossings reconciled in {:.1} ms ({} open)",
                t1.elapsed().as_secs_f64() * 1e3,
                self.open.len()
            );
        }
        let error = discovered.err().map(|e| e.to_string());
        self.outcome(reason, error, failures)
    }

    fn outcome(
        &self,
        reason: &'static str,
        error: Option<String>,
        failures: Vec<String>,
    ) -> Outcome {
        let bridges = self.link.bridges();
        Outcome {
            reason,
            error,
            failures,
            carried: self
                .open
                .iter()
                .filter(|(h, _)| bridges.contains(h))
                .map(|(_, o)| o.name.clone())
                .collect(),
        }
    }

    /// Opens a crossing for every service the link bridges now and closes
    /// the others; the failures not said before.
    fn reconcile(&mut self) -> Vec<String> {
        let registry = self.registry.borrow();
        let gone: Vec<ServiceHash> = self
            .open
            .iter()
            .filter(|(h, o)| registry.open.get(h).is_none_or(|(_, d)| *d != o.descriptor))
            .map(|(h, _)| *h)
            .collect();
        for h in gone {
            self.open.remove(&h);
            self.data.send(Command::Remove(h));
        }
        let mut failures = Vec::new();
        // The data hops first: opening a crossing takes milliseconds (two
        // shared-memory ports), more in a debug build, and after a restart
        // the run waits for them, not for `stats`.
        let mut todo: Vec<_> = registry
            .open
            .iter()
            .filter(|(h, _)| !self.open.contains_key(h))
            .collect();
        todo.sort_by_key(|(_, (_, d))| rank(d.name.as_str()));
        for (h, (_, d)) in todo {
            let name = d.name.as_str().to_string();
            match crossing::open(self.link.node(), &self.session, d, &self.counters) {
                Ok((inbound, outbound)) => {
                    self.data.send(Command::Add(*h, Box::new(outbound)));
                    self.said.remove(&name);
                    self.open.insert(
                        *h,
                        Open {
                            descriptor: d.clone(),
                            name,
                            inbound,
                        },
                    );
                }
                Err(e) => {
                    if self.said.insert(name) {
                        failures.push(e.to_string());
                    }
                }
            }
        }
        failures
    }

    /// Subscribes each data hop to the peer's frames while a process here
    /// reads it (and only then: see `crossing::Inbound`).
    fn tend(&mut self) {
        for o in self.open.values_mut() {
            match o.inbound.tend(&self.session, &self.counters) {
                Ok(true) if self.trace => eprintln!(
                    "bridge: trace: {} {} the peer's frames",
                    o.name,
                    if o.inbound.subscribed() {
                        "takes"
                    } else {
                        "no longer takes"
                    }
                ),
                Ok(_) => {}
                Err(e) => {
                    if self.said.insert(o.name.clone()) {
                        eprintln!("bridge: warning: {e}; retrying");
                    }
                }
            }
        }
    }

    fn propagate(&mut self) {
        match self.link.propagate() {
            Ok(()) => self.propagate_failed = false,
            Err(e) if !self.propagate_failed => {
                self.propagate_failed = true;
                eprintln!("bridge: warning: propagation of the link failed ({e}); retrying");
            }
            Err(_) => {}
        }
    }
}

/// The order crossings are opened in: data hops, then heartbeats and
/// commands, then the rest.
fn rank(service: &str) -> u8 {
    let ends = |s: &str| service.ends_with(&format!("/{s}"));
    if crossing::is_hop(service) {
        0
    } else if ends(protocol::SERVICE_STATUS) || ends(protocol::SERVICE_CONTROL) {
        1
    } else {
        2
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_data_hops_are_opened_first() {
        assert_eq!(rank("ns/command/master_to_slave"), 0);
        assert_eq!(rank("ns/feedback/shim_to_master"), 0);
        assert_eq!(rank("ns/status"), 1);
        assert_eq!(rank("ns/control"), 1);
        assert_eq!(rank("ns/stats"), 2);
    }
}
