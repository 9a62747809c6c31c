//! iceoryx2 plumbing shared by every process: per-namespace config, nodes
//! without iceoryx2's own signal handler, pub-sub ports with one QoS, and
//! stale-resource cleanup.
//!
//! # Signal handling
//! By default an iceoryx2 `Node` registers handlers for SIGINT and SIGTERM
//! (`SignalHandlingMode::HandleTerminationRequests`) and reports them through
//! `Node::wait()` as `NodeWaitFailure::TerminationRequest`/`Interrupt`. Our
//! processes install their own handler (it must drive the safe state), so
//! [`make_node`] builds nodes with `NodeBuilder::signal_handling_mode(
//! SignalHandlingMode::Disabled)`: no handler is registered and iceoryx2 never
//! swallows a signal meant for the runtime.
//!
//! # Subscriber buffers
//! The link delay is *not* realised by leaving samples in iceoryx2's queue:
//! the shim drains its subscribers every cycle, stamps `shim_rx_ns`, and keeps
//! delayed samples in its own link-model queue (per-sample delay draws and
//! reordering need that). The iceoryx2 buffer only has to absorb a stall of
//! the reader, so it is sized for 1 kHz × 0.5 s ([`DATA_BUFFER`] = 512), not for
//! the full ~1 s delay. Safe overflow is on: a publisher never blocks on a slow
//! subscriber (the oldest sample is dropped, which the validator sees as a gap).

use core::fmt::Debug;

use iceoryx2::config::Config;
use iceoryx2::node::{NodeCreationFailure, NodeListFailure};
use iceoryx2::port::publisher::{Publisher, PublisherCreateError};
use iceoryx2::port::subscriber::{Subscriber, SubscriberCreateError};
use iceoryx2::prelude::{
    CallbackProgression, FileName, Node, NodeBuilder, NodeName, NodeState, SemanticString,
    SemanticStringError, ServiceName, SignalHandlingMode, ZeroCopySend, ipc,
};
use iceoryx2::service::builder::publish_subscribe::PublishSubscribeOpenOrCreateError;
use iceoryx2::service::service_name::ServiceNameError;

use crate::access::{AccessError, SHM_DIR, check_access, env_root};
use crate::services::service_name;

/// Errors of the iceoryx2 helpers (setup-time only, never in a loop).
#[derive(Debug, thiserror::Error)]
pub enum ProtocolError {
    #[error("namespace must not be empty")]
    EmptyNamespace,
    #[error("invalid iceoryx2 prefix derived from namespace {namespace:?}: {source}")]
    InvalidPrefix {
        namespace: String,
        source: SemanticStringError,
    },
    #[error("invalid node name {name:?}: {source}")]
    InvalidNodeName {
        name: String,
        source: SemanticStringError,
    },
    #[error("invalid service name {name:?}: {source}")]
    InvalidServiceName {
        name: String,
        source: ServiceNameError,
    },
    /// The preflight found iceoryx2's files out of reach ([`check_access`]).
    #[error(transparent)]
    Access(#[from] AccessError),
    #[error("cannot create iceoryx2 node: {0}")]
    NodeCreation(#[from] NodeCreationFailure),
    #[error("cannot open or create service {name:?}: {source}")]
    Service {
        name: String,
        source: PublishSubscribeOpenOrCreateError,
    },
    #[error("cannot create publisher on {name:?}: {source}")]
    Publisher {
        name: String,
        source: PublisherCreateError,
    },
    #[error("cannot create subscriber on {name:?}: {source}")]
    Subscriber {
        name: String,
        source: SubscriberCreateError,
    },
    #[error("cannot list iceoryx2 nodes: {0}")]
    NodeList(#[from] NodeListFailure),
}

/// Subscriber buffer for the data hops: 1 kHz × 0.5 s, rounded up.
pub const DATA_BUFFER: usize = 512;

/// Quality of service of one pub-sub service. Every process opening a service
/// must use the same values (a smaller existing service fails to open), so the
/// runtime should only use the presets below.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ServiceQos {
    /// Samples a late subscriber receives on connection (service maximum).
    pub history_size: usize,
    /// Service maximum and each subscriber's buffer.
    pub buffer_size: usize,
    /// ≥ 2 so a restarted process (or a rogue-publisher test) can attach
    /// while the old port is not yet cleaned up; a bridge takes one more on
    /// a service it receives from the other host (besides the link's own).
    pub max_publishers: usize,
    pub max_subscribers: usize,
    pub max_nodes: usize,
}

impl ServiceQos {
    /// Command and feedback hops.
    pub const DATA: Self = Self {
        history_size: 0,
        buffer_size: DATA_BUFFER,
        max_publishers: 4,
        max_subscribers: 4,
        max_nodes: 16,
    };
    /// Heartbeats of every process (≤ 1 kHz each, drained by the supervisor).
    pub const STATUS: Self = Self {
        history_size: 0,
        buffer_size: DATA_BUFFER,
        max_publishers: 8,
        max_subscribers: 8,
        max_nodes: 16,
    };
    /// Interval statistics of every process (a few per second each, read by
    /// monitors); history 1 so a monitor that attaches sees every process's
    /// latest at once.
    pub const STATS: Self = Self {
        history_size: 1,
        buffer_size: 64,
        max_publishers: 8,
        max_subscribers: 8,
        max_nodes: 24,
    };
    /// Telemetry frames of every process's writer thread (about 2000 a
    /// second from the master and the shim, read by live viewers): 1024
    /// frames is 0.5 s of a viewer's stall (a loaded machine starves it);
    /// a viewer that falls further behind loses the oldest (the frames'
    /// `seq` says how many). The segment is 4 KiB × subscribers × buffer:
    /// ~8 MiB per process.
    pub const TELEMETRY: Self = Self {
        history_size: 0,
        buffer_size: 1024,
        max_publishers: 8,
        max_subscribers: 2,
        max_nodes: 24,
    };
    /// Supervisor commands; history 1 so a process that subscribes after the
    /// start command still receives it.
    pub const CONTROL: Self = Self {
        history_size: 1,
        buffer_size: 16,
        max_publishers: 3,
        max_subscribers: 8,
        max_nodes: 16,
    };
}

/// FNV-1a: a stable, dependency-free hash so the prefix is the same in
/// every process and across builds.
fn fnv1a64(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in bytes {
        h ^= u64::from(*b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// The iceoryx2 `global.prefix` for `namespace`: `tp_<sanitised>_<hash>_`.
///
/// Only `[A-Za-z0-9_-]` survive sanitising (a superset of what a shm name may
/// safely hold is not portable), truncated to 40 bytes; the hash of the raw
/// namespace keeps `a/b` and `a_b` (or long names sharing a prefix) apart.
pub fn namespace_prefix(namespace: &str) -> Result<String, ProtocolError> {
    if namespace.is_empty() {
        return Err(ProtocolError::EmptyNamespace);
    }
    let clean: String = namespace
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .take(40)
        .collect();
    Ok(format!(
        "tp_{clean}_{:016x}_",
        fnv1a64(namespace.as_bytes())
    ))
}

/// iceoryx2's built-in default config (not the global config file, so every
/// process agrees) with `global.prefix` derived from `namespace`: shared
/// memory and node files of two namespaces never collide. The root path is
/// iceoryx2's default unless `TELEPASS_IPC_ROOT` ([`crate::ROOT_ENV`]) names
/// one (children inherit it, so a deployment agrees on it too).
pub fn ipc_config(namespace: &str) -> Result<Config, ProtocolError> {
    let prefix = namespace_prefix(namespace)?;
    let file_name =
        FileName::new(prefix.as_bytes()).map_err(|source| ProtocolError::InvalidPrefix {
            namespace: namespace.to_owned(),
            source,
        })?;
    let mut config = Config::default();
    config.global.prefix = file_name;
    if let Some(root) = env_root()? {
        config.global.set_root_path(&root);
    }
    Ok(config)
}

/// [`ipc_config`] after the [`check_access`] preflight: what every process
/// uses before its first iceoryx2 call.
pub(crate) fn checked_config(namespace: &str) -> Result<Config, ProtocolError> {
    let config = ipc_config(namespace)?;
    check_access(namespace, &config)?;
    Ok(config)
}

/// The preflight alone: `Err` says which folder, segment or file of
/// iceoryx2 this process may not use, whose it is, and what to do. `telepass
/// run`/`soak` call it before they create or spawn anything (so the message
/// appears once); [`make_node`] and [`cleanup_dead_nodes`] call it too.
pub fn preflight(namespace: &str) -> Result<(), ProtocolError> {
    checked_config(namespace).map(drop)
}

/// A node in `namespace` named `name`, with iceoryx2's signal handling
/// disabled so the runtime's own SIGINT/SIGTERM handler decides.
pub fn make_node(namespace: &str, name: &str) -> Result<Node<ipc::Service>, ProtocolError> {
    let config = checked_config(namespace)?;
    let node_name = NodeName::new(name).map_err(|source| ProtocolError::InvalidNodeName {
        name: name.to_owned(),
        source,
    })?;
    let had_mgmt = has_mgmt_segment(&config);
    let node = NodeBuilder::new()
        .name(&node_name)
        .config(&config)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>();
    node.map_err(|e| {
        // iceoryx2 opens the management segment before it writes the node's
        // files; a failure the preflight did not foresee must not leave it.
        if !had_mgmt && has_mgmt_segment(&config) {
            // SAFETY: the segment did not exist when this call began and no
            // node of ours came to be; a sibling that opened it meanwhile
            // keeps its mapping (iceoryx2 only restarts its node counter).
            let _ =
                unsafe { iceoryx2::testing::remove_global_mgmt_segment::<ipc::Service>(&config) };
        }
        ProtocolError::NodeCreation(e)
    })
}

/// Whether `/dev/shm` holds the namespace's management segment.
fn has_mgmt_segment(config: &Config) -> bool {
    let prefix = config.global.prefix.as_bytes();
    std::fs::read_dir(SHM_DIR).is_ok_and(|list| {
        list.flatten().any(|e| {
            let n = e.file_name();
            let n = std::os::unix::ffi::OsStrExt::as_bytes(n.as_os_str());
            n.starts_with(prefix) && n.ends_with(b".global_mgmt")
        })
    })
}

/// Result of [`cleanup_dead_nodes`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct CleanupReport {
    /// Dead nodes whose stale resources were removed.
    pub cleaned: usize,
    /// Dead nodes that could not be cleaned (permissions, or another process
    /// is cleaning them right now).
    pub failed: usize,
}

/// Removes the stale resources of every dead node (crashed process) in
/// `namespace`. Call it at process start, before creating the node.
pub fn cleanup_dead_nodes(namespace: &str) -> Result<CleanupReport, ProtocolError> {
    let config = checked_config(namespace)?;
    let mut report = CleanupReport::default();
    Node::<ipc::Service>::list(&config, |state| {
        if let NodeState::Dead(view) = state {
            match view.try_remove_stale_resources() {
                Ok(()) => report.cleaned += 1,
                Err(_) => report.failed += 1,
            }
        }
        CallbackProgression::Continue
    })?;
    Ok(report)
}

fn open_service<T: Debug + ZeroCopySend + 'static>(
    node: &Node<ipc::Service>,
    full_name: &str,
    qos: &ServiceQos,
) -> Result<
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, T, ()>,
    ProtocolError,
> {
    let name = ServiceName::new(full_name).map_err(|source| ProtocolError::InvalidServiceName {
        name: full_name.to_owned(),
        source,
    })?;
    node.service_builder(&name)
        .publish_subscribe::<T>()
        .history_size(qos.history_size)
        .subscriber_max_buffer_size(qos.buffer_size)
        .max_publishers(qos.max_publishers)
        .max_subscribers(qos.max_subscribers)
        .max_nodes(qos.max_nodes)
        .enable_safe_overflow(true)
        .open_or_create()
        .map_err(|source| ProtocolError::Service {
            name: full_name.to_owned(),
            source,
        })
}

/// Publisher for `{namespace}/{service}` (`service` is a `SERVICE_*` name).
/// The port keeps the service alive; the factory can be dropped.
pub fn open_publisher<T: Debug + ZeroCopySend + 'static>(
    node: &Node<ipc::Service>,
    namespace: &str,
    service: &str,
    qos: &ServiceQos,
) -> Result<Publisher<ipc::Service, T, ()>, ProtocolError> {
    let full = service_name(namespace, service);
    open_service::<T>(node, &full, qos)?
        .publisher_builder()
        .create()
        .map_err(|source| ProtocolError::Publisher { name: full, source })
}

/// How many publishers `{namespace}/{service}` has now (a device checks
/// it is the only one serving its state).
pub fn publisher_count<T: Debug + ZeroCopySend + 'static>(
    node: &Node<ipc::Service>,
    namespace: &str,
    service: &str,
    qos: &ServiceQos,
) -> Result<usize, ProtocolError> {
    use iceoryx2::prelude::PortFactory as _;
    let full = service_name(namespace, service);
    Ok(open_service::<T>(node, &full, qos)?
        .dynamic_config()
        .number_of_publishers())
}

/// A publisher's service, kept beside it: its dynamic config says how
/// many subscribers read (a writer that encodes only for readers asks).
pub type PubSubService<T> =
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, T, ()>;

/// A publisher and its service.
pub type PublisherWithService<T> = (Publisher<ipc::Service, T, ()>, PubSubService<T>);

/// [`open_publisher`], returning the service too.
pub fn open_publisher_with_service<T: Debug + ZeroCopySend + 'static>(
    node: &Node<ipc::Service>,
    namespace: &str,
    service: &str,
    qos: &ServiceQos,
) -> Result<PublisherWithService<T>, ProtocolError> {
    let full = service_name(namespace, service);
    let factory = open_service::<T>(node, &full, qos)?;
    let publisher = factory
        .publisher_builder()
        .create()
        .map_err(|source| ProtocolError::Publisher { name: full, source })?;
    Ok((publisher, factory))
}

/// Subscriber for `{namespace}/{service}` with buffer `qos.buffer_size` and
/// history request `qos.history_size`.
pub fn open_subscriber<T: Debug + ZeroCopySend + 'static>(
    node: &Node<ipc::Service>,
    namespace: &str,
    service: &str,
    qos: &ServiceQos,
) -> Result<Subscriber<ipc::Service, T, ()>, ProtocolError> {
    let full = service_name(namespace, service);
    open_service::<T>(node, &full, qos)?
        .subscriber_builder()
        .buffer_size(qos.buffer_size)
        .history_request(qos.history_size)
        .create()
        .map_err(|source| ProtocolError::Subscriber { name: full, source })
}

/// Writes `value` straight into a loaned shared-memory slot and sends it;
/// false when iceoryx2 refused the loan or the send (the caller counts it).
#[inline]
pub fn publish<T: Debug + ZeroCopySend + Copy>(
    p: &Publisher<ipc::Service, T, ()>,
    value: T,
) -> bool {
    match p.loan_uninit() {
        Ok(slot) => slot.write_payload(value).send().is_ok(),
        Err(_) => false,
    }
}

#[cfg(test)]
mod tests;
