//! The SDK's WebSocket server and the thread that feeds it: one channel per
//! topic (made when its first message comes, with that message's schema),
//! each message logged with the recording's log time. The SDK queues
//! messages per client (`BACKLOG`, oldest dropped when a client is slow;
//! its control queue full drops the client) and sends only what a client
//! subscribed to.

use std::collections::{BTreeMap, HashMap};
use std::io::Write as _;
use std::net::SocketAddr;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use foxglove::{ChannelBuilder, Context, PartialMetadata, RawChannel, Schema, WebSocketServer};

use crate::error::ViewerError;
use crate::messages::{Message, Skip};
use crate::source::Source;
use crate::{ViewerSpec, exposure_warning};

/// Messages queued per client: about a second of a run (the master and
/// the shim each give ~2000 a second when everything is subscribed).
const BACKLOG: usize = 8192;
/// How often the feeding thread drains iceoryx2 (frames wait in the
/// writers' 256-frame queues meanwhile, ~0.1 s of them).
const POLL: Duration = Duration::from_millis(2);
const REPORT_EVERY: Duration = Duration::from_secs(1);

/// A line on stdout that never panics (a closed pipe is ignored).
pub(crate) fn say(line: &str) {
    let mut out = std::io::stdout().lock();
    let _ = writeln!(out, "{line}");
    let _ = out.flush();
}

/// A running server.
#[derive(Debug)]
pub struct Server {
    addr: SocketAddr,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<Result<(), ViewerError>>>,
}

impl Server {
    /// Binds (so the address is known when this returns: port 0 picks one)
    /// and starts feeding it from `spec.namespace`.
    pub fn start(spec: &ViewerSpec) -> Result<Self, ViewerError> {
        crate::log::install();
        let ctx = Context::new();
        let handle = WebSocketServer::new()
            .name(format!("telepass {}", spec.namespace))
            .bind(spec.addr.ip().to_string(), spec.addr.port())
            .message_backlog_size(BACKLOG)
            .context(&ctx)
            .start_blocking()
            .map_err(|e| ViewerError::Server {
                addr: spec.addr.to_string(),
                why: e.to_string(),
            })?;
        let addr = SocketAddr::new(spec.addr.ip(), handle.port());
        if let Some(w) = exposure_warning(&addr) {
            say(&w);
        }
        say(&format!(
            "viewer: serving namespace {} on ws://{addr} (subprotocol foxglove.sdk.v1)",
            spec.namespace
        ));
        let stop = Arc::new(AtomicBool::new(false));
        let (stop2, ns) = (stop.clone(), spec.namespace.clone());
        let thread = std::thread::Builder::new()
            .name("viewer".into())
            .spawn(move || {
                let fed = feed(&ns, &ctx, &stop2);
                handle.stop().wait_blocking();
                fed
            })
            .map_err(|e| ViewerError::Thread(e.to_string()))?;
        Ok(Self {
            addr,
            stop,
            thread: Some(thread),
        })
    }

    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// The feeding thread ended on its own (an error).
    pub fn ended(&self) -> bool {
        self.thread.as_ref().is_none_or(|t| t.is_finished())
    }

    /// Stops feeding, closes every client and the namespace's leftovers.
    pub fn stop(mut self) -> Result<(), ViewerError> {
        self.stop.store(true, Ordering::Release);
        match self.thread.take().map(|t| t.join()) {
            Some(Ok(r)) => r,
            Some(Err(_)) => Err(ViewerError::Thread("the viewer thread panicked".into())),
            None => Ok(()),
        }
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Release);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// One SDK channel per topic.
struct Channels {
    ctx: Arc<Context>,
    by_topic: HashMap<String, Option<Arc<RawChannel>>>,
    /// Messages handed to the SDK per topic while a client subscribed
    /// (said when the server stops: what a client can count against).
    served: BTreeMap<String, u64>,
}

impl Channels {
    fn log(&mut self, m: &Message) {
        let ctx = &self.ctx;
        let ch = self.by_topic.entry(m.topic.clone()).or_insert_with(|| {
            let (name, schema) = m.schema();
            let data = serde_json::to_vec(&schema).unwrap_or_default();
            let mut b = ChannelBuilder::new(&m.topic)
                .message_encoding("json")
                .schema(Schema::new(name, "jsonschema", data))
                .add_metadata("role", m.role.name())
                .context(ctx);
            if let Some(mode) = m.mode {
                b = b.add_metadata("mode", mode.name());
            }
            match b.build_raw() {
                Ok(c) => Some(c),
                Err(e) => {
                    say(&format!("viewer: channel {} not served: {e}", m.topic));
                    None
                }
            }
        });
        if let Some(ch) = ch {
            // Not encoded for nobody: a channel no client subscribed to
            // costs this check.
            if ch.has_sinks() {
                let meta = PartialMetadata {
                    log_time: Some(m.log_time_ns),
                };
                ch.log_with_meta(&m.json, meta);
                *self.served.entry(m.topic.clone()).or_default() += 1;
            }
        }
    }
}

/// The feeding loop, until `stop`.
fn feed(namespace: &str, ctx: &Arc<Context>, stop: &AtomicBool) -> Result<(), ViewerError> {
    let mut source = Source::new(namespace);
    let mut channels = Channels {
        ctx: ctx.clone(),
        by_topic: HashMap::new(),
        served: BTreeMap::new(),
    };
    let (mut attached, mut next_report) = (false, Instant::now() + REPORT_EVERY);
    let (mut lost_said, mut skipped_said) = (HashMap::new(), HashMap::new());
    while !stop.load(Ordering::Acquire) {
        let now_attached = source.poll(&mut |m| channels.log(&m))?;
        if now_attached && !attached {
            say(&format!("viewer: attached to namespace {namespace}"));
        }
        attached = now_attached;
        let now = Instant::now();
        if now >= next_report {
            next_report = now + REPORT_EVERY;
            for (role, n) in &source.frames.lost {
                let before = lost_said.insert(*role, *n).unwrap_or(0);
                if *n > before {
                    say(&format!(
                        "viewer: lost {} telemetry frames from the {role} (seq gaps: this viewer fell \
                         behind, or the writer shed them to stay on time)",
                        n - before
                    ));
                }
            }
            for (why, n) in &source.frames.skipped {
                let before = skipped_said.insert(*why, *n).unwrap_or(0);
                if *n > before {
                    let what = match why {
                        Skip::Header => "with an unknown kind, role, mode or hop",
                        Skip::Json => "that are not JSON objects",
                        Skip::Fragment => "whose first part was lost",
                    };
                    say(&format!(
                        "viewer: skipped {} telemetry messages {what}",
                        n - before
                    ));
                }
            }
        }
        std::thread::sleep(if attached { POLL } else { 10 * POLL });
    }
    for (topic, n) in &channels.served {
        say(&format!("viewer: served {n} messages on {topic}"));
    }
    Ok(())
}
