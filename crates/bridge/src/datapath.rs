//! The data path's thread: local samples out to the peers.
//!
//! It sleeps in [`wake::wait`] until a publisher of a crossing service
//! notifies its wake (every telepass process does on the services that
//! cross), the bridge rings its bell (a crossing opened or closed, its own
//! heartbeat, stop), or the poll period ends, then sends what every
//! crossing holds. The poll is only for publishers that do not notify
//! (another client, a process started before its bridge): it starts at
//! `[bridge] poll_us` and doubles up to [`POLL_MAX`] while it finds nothing
//! a notification did not announce, so an idle bridge sleeps. Inbound
//! frames never pass here (see [`crate::crossing`]).

use std::collections::BTreeMap;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, Sender, channel};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use iceoryx2::port::listener::Listener;
use iceoryx2::service::service_hash::ServiceHash;

use crate::crossing::{Outbound, S};
use crate::error::BridgeError;
use crate::wake::{self, Bell};

/// The longest sleep between polls of an idle bridge.
pub(crate) const POLL_MAX: Duration = Duration::from_millis(20);

/// What the other threads tell the data path.
pub(crate) enum Command {
    /// The wake listeners of the services that cross.
    Listen(Vec<Listener<S>>),
    Add(ServiceHash, Box<Outbound>),
    Remove(ServiceHash),
}

/// The running data path.
pub(crate) struct DataPath {
    thread: Option<JoinHandle<()>>,
    commands: Sender<Command>,
    bell: Arc<Bell>,
    stop: Arc<AtomicBool>,
}

impl DataPath {
    /// Starts the thread; `poll` is the shortest poll period; `trace`: a
    /// line a second on stderr (wake-ups, frames sent, time busy).
    pub(crate) fn spawn(poll: Duration, trace: bool) -> Result<Self, BridgeError> {
        let bell = Arc::new(Bell::new().map_err(|e| BridgeError::Wake(format!("eventfd: {e}")))?);
        let stop = Arc::new(AtomicBool::new(false));
        let (commands, rx) = channel();
        let thread = std::thread::Builder::new()
            .name("bridge-data".into())
            .spawn({
                let (bell, stop) = (bell.clone(), stop.clone());
                move || run(&rx, &bell, &stop, poll, trace)
            })
            .map_err(|e| BridgeError::Thread(e.to_string()))?;
        Ok(Self {
            thread: Some(thread),
            commands,
            bell,
            stop,
        })
    }

    /// A handle the discovery thread sends crossings through.
    pub(crate) fn handle(&self) -> Handle {
        Handle {
            commands: self.commands.clone(),
            bell: self.bell.clone(),
        }
    }

    /// Something local to send now (the bridge's own heartbeat).
    pub(crate) fn ring(&self) {
        self.bell.ring();
    }

    /// Sends what is pending a last time, then stops.
    pub(crate) fn stop(self) {
        drop(self);
    }
}

impl Drop for DataPath {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        self.bell.ring();
        if let Some(t) = self.thread.take()
            && t.join().is_err()
        {
            eprintln!("bridge: warning: the data path panicked");
        }
    }
}

/// Sends commands to the data path and wakes it for them.
#[derive(Clone)]
pub(crate) struct Handle {
    commands: Sender<Command>,
    bell: Arc<Bell>,
}

impl Handle {
    pub(crate) fn send(&self, c: Command) {
        // The data path gone means the bridge is stopping: nothing to do.
        let _ = self.commands.send(c);
        self.bell.ring();
    }
}

fn run(rx: &Receiver<Command>, bell: &Bell, stop: &AtomicBool, poll: Duration, trace: bool) {
    let mut out: BTreeMap<ServiceHash, Box<Outbound>> = BTreeMap::new();
    let mut listeners: Vec<Listener<S>> = Vec::new();
    let mut fds = vec![wake::readable(bell.fd())];
    let mut period = poll;
    let mut wait_failed = false;
    let mut stats = Stats::new(trace);
    loop {
        let woken = match wake::wait(&mut fds, period) {
            Ok(n) => n,
            Err(e) => {
                if !wait_failed {
                    wait_failed = true;
                    eprintln!("bridge: warning: the data path cannot wait ({e}); polling");
                }
                0
            }
        };
        let t0 = Instant::now();
        if fds[0].revents != 0 {
            bell.clear();
        }
        for (l, fd) in listeners.iter().zip(&fds[1..]) {
            if fd.revents != 0 {
                // Drained so the next publish notifies again.
                let _ = l.try_wait(|_| {});
            }
        }
        while let Ok(c) = rx.try_recv() {
            match c {
                Command::Listen(ls) => {
                    listeners = ls;
                    fds.truncate(1);
                    fds.extend(
                        listeners
                            .iter()
                            .map(|l| wake::readable(wake::listener_fd(l))),
                    );
                }
                Command::Add(hash, o) => {
                    out.insert(hash, o);
                }
                Command::Remove(hash) => {
                    out.remove(&hash);
                }
            }
        }
        let sent: usize = out.values_mut().map(|o| o.drain()).sum();
        stats.add(sent, t0.elapsed());
        if stop.load(Ordering::Relaxed) {
            return;
        }
        // A poll that found what no notification announced: someone
        // publishes without waking the bridge, poll as asked.
        if woken == 0 {
            period = if sent > 0 {
                poll
            } else {
                (period * 2).min(POLL_MAX.max(poll))
            };
        }
        for f in &mut fds {
            f.revents = 0;
        }
    }
}

/// The data path's own figures, a line a second when traced.
struct Stats {
    on: bool,
    since: Instant,
    wakes: u64,
    sent: usize,
    busy: Duration,
}

impl Stats {
    fn new(on: bool) -> Self {
        Self {
            on,
            since: Instant::now(),
            wakes: 0,
            sent: 0,
            busy: Duration::ZERO,
        }
    }

    fn add(&mut self, sent: usize, busy: Duration) {
        if !self.on {
            return;
        }
        self.wakes += 1;
        self.sent += sent;
        self.busy += busy;
        if self.since.elapsed() >= Duration::from_secs(1) {
            eprintln!(
                "bridge: trace: data path: {} wake-up(s), {} frame(s) out, busy {:.1} ms in {:.2} s",
                self.wakes,
                self.sent,
                self.busy.as_secs_f64() * 1e3,
                self.since.elapsed().as_secs_f64()
            );
            *self = Self::new(true);
        }
    }
}
