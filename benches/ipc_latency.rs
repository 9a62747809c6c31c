//! IPC latency between two pinned processes: the runtime's typed services
//! (master command out, slave feedback back) against bare iceoryx2 with a
//! `u64`, UDP on loopback and a Unix datagram socket, busy-polling and
//! event-driven, all in one run. Harness-less: prints a table and writes
//! `target/telepass-bench/ipc_latency.json` plus one `.hlog` per path.
//!
//! `cargo bench --bench ipc_latency` (`-- --quick` for 10× fewer rounds).
//! Each path runs in [`PASSES`] blocks alternated with the others, merged.
//! `TELEPASS_IPC_PRIO=N` sets the SCHED_FIFO priority (default 80, 0 = none).
//!
//! The ping process (core 1) spawns its own binary again as the echo peer
//! (core 0) once per path. Round trip = ping's send-to-receive time; one way
//! = the echo's receive time minus the ping's send stamp carried in the
//! payload (one CLOCK_MONOTONIC on one machine), sent back in the reply.

use std::io::{BufRead, BufReader};
use std::os::unix::net::UnixDatagram;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, SystemTime};

use anyhow::{Context, Result, anyhow, bail};
use iceoryx2::config::Config;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::prelude::{
    CallbackProgression, FileName, Node, NodeBuilder, NodeName, NodeState, SemanticString,
    ServiceName, ipc,
};
use protocol::{
    CommandSample, FeedbackSample, Hop, Wire, WirePcMode, make_node, namespace_prefix, service_name,
};
use rt::{HlogWriter, LatencyHistogram, RtRequest, now_ns};
use runtime::lanes::{RxLane, TxLane};
use testkit::bench;

const ECHO_ENV: &str = "TELEPASS_IPC_ECHO";
const NS_ENV: &str = "TELEPASS_IPC_NS";
const ROUNDS_ENV: &str = "TELEPASS_IPC_ROUNDS";
const SOCK_ENV: &str = "TELEPASS_IPC_SOCK";
const PRIO_ENV: &str = "TELEPASS_IPC_PRIO";
const PING_CORE: usize = 1;
const ECHO_CORE: usize = 0;
const DEFAULT_PRIO: u8 = 80;
/// Blocks per path, run alternately (each with a fresh echo and its own
/// warm-up). With 5, a path's block saw a different second of the VM than
/// its reference's: the lanes' p99 over the raw drain (the same work)
/// went from ×0.77 to ×1.17 between runs; with 20, ×0.87 to ×1.11.
const PASSES: usize = 20;
/// Histogram ceiling: a reply slower than 1 s saturates (and is counted).
const HIST_MAX_NS: u64 = 1_000_000_000;
/// A peer silent this long is dead: fail the path instead of hanging.
const PEER_TIMEOUT: Duration = Duration::from_secs(5);

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum PathKind {
    Telepass,
    IoxSamples,
    IoxSamplesDrain,
    Iox,
    TelepassEvent,
    IoxEvent,
    Udp,
    Unix,
}

names::names!(PathKind {
    Telepass => "telepass",
    IoxSamples => "iceoryx2_samples",
    IoxSamplesDrain => "iceoryx2_samples_drain",
    Iox => "iceoryx2_u64",
    TelepassEvent => "telepass_event",
    IoxEvent => "iceoryx2_u64_event",
    Udp => "udp_loopback",
    Unix => "unix_datagram",
});

impl PathKind {
    /// Busy-polling paths are cheap per round; blocking ones sleep twice per round.
    const fn rounds(self, quick: bool) -> usize {
        let n = match self {
            PathKind::Telepass
            | PathKind::IoxSamples
            | PathKind::IoxSamplesDrain
            | PathKind::Iox => 100_000,
            _ => 20_000,
        };
        if quick { n / 10 } else { n }
    }

    const fn evented(self) -> bool {
        matches!(self, PathKind::TelepassEvent | PathKind::IoxEvent)
    }
}

// ---------------------------------------------------------------- helpers

fn prio() -> u8 {
    std::env::var(PRIO_ENV)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(DEFAULT_PRIO)
}

/// Pin + SCHED_FIFO (+ mlockall) the calling thread the way the runtime's
/// processes do; what the kernel refused is returned, not fatal.
fn apply_rt(core: usize) -> rt::RtApplied {
    let cores = bench::online_cpus();
    let p = prio();
    rt::apply(&RtRequest {
        core: (cores > core).then_some(core),
        priority: (p > 0).then_some(p),
        mlockall: true,
        prefault_stack_kib: 256,
    })
}

/// The echo inherits the ping's single-core mask, and `rt::apply` (rightly)
/// refuses to pin outside the inherited set: reopen it to every online CPU.
fn widen_affinity() {
    // SAFETY: a zeroed cpu_set_t is a valid empty set; CPU_SET indexes within
    // CPU_SETSIZE; sched_setaffinity only reads the set.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        for cpu in 0..bench::online_cpus().min(libc::CPU_SETSIZE as usize) {
            libc::CPU_SET(cpu, &mut set);
        }
        libc::sched_setaffinity(0, size_of::<libc::cpu_set_t>(), &set);
    }
}

/// Busy-polls `f` until it yields, failing after [`PEER_TIMEOUT`]. The clock
/// is read only every 4096 polls so the poll loop stays tight.
#[inline]
fn poll<T>(f: &mut impl FnMut() -> Result<Option<T>>) -> Result<T> {
    let deadline = now_ns() + PEER_TIMEOUT.as_nanos() as u64;
    let mut spins = 0u32;
    loop {
        if let Some(v) = f()? {
            return Ok(v);
        }
        spins = spins.wrapping_add(1);
        if spins.is_multiple_of(4096) && now_ns() > deadline {
            bail!("peer silent for {PEER_TIMEOUT:?}");
        }
    }
}

/// Sleeps on the listener until notified, then takes the sample; a wake-up
/// without a sample (stale event) waits again.
#[inline]
fn wait_event<T>(
    listener: &Listener<ipc::Service>,
    f: &mut impl FnMut() -> Result<Option<T>>,
) -> Result<T> {
    let deadline = now_ns() + PEER_TIMEOUT.as_nanos() as u64;
    loop {
        listener
            .timed_wait(|_| {}, PEER_TIMEOUT)
            .map_err(|e| anyhow!("listener wait: {e:?}"))?;
        if let Some(v) = f()? {
            return Ok(v);
        }
        if now_ns() > deadline {
            bail!("peer silent for {PEER_TIMEOUT:?}");
        }
    }
}

fn event_ports(
    node: &Node<ipc::Service>,
    tx_name: &str,
    rx_name: &str,
) -> Result<(Notifier<ipc::Service>, Listener<ipc::Service>)> {
    let open = |name: &str| -> Result<_> {
        let sn = ServiceName::new(name).map_err(|e| anyhow!("service name {name}: {e:?}"))?;
        node.service_builder(&sn)
            .event()
            .open_or_create()
            .map_err(|e| anyhow!("event service {name}: {e:?}"))
    };
    let notifier = open(tx_name)?
        .notifier_builder()
        .create()
        .map_err(|e| anyhow!("notifier {tx_name}: {e:?}"))?;
    let listener = open(rx_name)?
        .listener_builder()
        .create()
        .map_err(|e| anyhow!("listener {rx_name}: {e:?}"))?;
    Ok((notifier, listener))
}

fn notify(n: &Notifier<ipc::Service>) -> Result<()> {
    n.notify().map_err(|e| anyhow!("notify: {e:?}"))?;
    Ok(())
}

/// The bare-iceoryx2 paths use iceoryx2's default config with only a
/// run-unique prefix, so the end-of-run cleanup can find every file.
fn bare_config(ns: &str) -> Result<Config> {
    let mut c = Config::default();
    let prefix = format!("tpbare_{ns}_");
    c.global.prefix =
        FileName::new(prefix.as_bytes()).map_err(|e| anyhow!("prefix {prefix}: {e:?}"))?;
    Ok(c)
}

fn bare_node(ns: &str, name: &str) -> Result<Node<ipc::Service>> {
    let nn = NodeName::new(name).map_err(|e| anyhow!("node name: {e:?}"))?;
    NodeBuilder::new()
        .name(&nn)
        .config(&bare_config(ns)?)
        .create::<ipc::Service>()
        .map_err(|e| anyhow!("node: {e:?}"))
}

type BarePorts = (
    iceoryx2::port::publisher::Publisher<ipc::Service, u64, ()>,
    iceoryx2::port::subscriber::Subscriber<ipc::Service, u64, ()>,
);

/// Publisher on `tx`, subscriber on `rx`, iceoryx2 default QoS.
fn bare_ports(node: &Node<ipc::Service>, tx: &str, rx: &str) -> Result<BarePorts> {
    let open = |name: &str| -> Result<_> {
        let sn = ServiceName::new(name).map_err(|e| anyhow!("service name {name}: {e:?}"))?;
        node.service_builder(&sn)
            .publish_subscribe::<u64>()
            .open_or_create()
            .map_err(|e| anyhow!("service {name}: {e:?}"))
    };
    let p = open(tx)?
        .publisher_builder()
        .create()
        .map_err(|e| anyhow!("publisher {tx}: {e:?}"))?;
    let s = open(rx)?
        .subscriber_builder()
        .create()
        .map_err(|e| anyhow!("subscriber {rx}: {e:?}"))?;
    Ok((p, s))
}

fn send_u64(p: &iceoryx2::port::publisher::Publisher<ipc::Service, u64, ()>, v: u64) -> Result<()> {
    let slot = p.loan_uninit().map_err(|e| anyhow!("loan: {e:?}"))?;
    slot.write_payload(v)
        .send()
        .map_err(|e| anyhow!("send: {e:?}"))?;
    Ok(())
}

const IOX_PING: &str = "bench/u64/ping";
const IOX_PONG: &str = "bench/u64/pong";
const EV_PING: &str = "bench/event/ping";
const EV_PONG: &str = "bench/event/pong";

fn sock_paths(ns: &str) -> (PathBuf, PathBuf) {
    let dir = std::env::temp_dir();
    (
        dir.join(format!("{ns}_ping.sock")),
        dir.join(format!("{ns}_echo.sock")),
    )
}

// ---------------------------------------------------------------- setup both sides share

/// The event ports of an evented path (notifier on `tx_name`, listener on
/// `rx_name`); none for a busy-polling one.
fn evented_ports(
    kind: PathKind,
    node: &Node<ipc::Service>,
    tx_name: &str,
    rx_name: &str,
) -> Result<Option<(Notifier<ipc::Service>, Listener<ipc::Service>)>> {
    Ok(if kind.evented() {
        Some(event_ports(node, tx_name, rx_name)?)
    } else {
        None
    })
}

type LaneRx<T> = RxLane<T, runtime::iox::IoxInbox<T>>;
type LaneTx<T> = TxLane<runtime::iox::IoxOutbox<T>>;

/// The runtime's receive path of `hop`: drain → count → validate → accept.
fn rx_lane<T: Wire>(node: &Node<ipc::Service>, ns: &str, hop: Hop, cap: u64) -> Result<LaneRx<T>> {
    Ok(RxLane::new(
        runtime::iox::inbox::<T>(node, ns, hop)?,
        hop,
        cap,
    )?)
}

/// The runtime's send path of `hop`: publish → count → mark.
fn tx_lane<T: Wire>(node: &Node<ipc::Service>, ns: &str, hop: Hop, cap: u64) -> Result<LaneTx<T>> {
    Ok(TxLane::new(
        runtime::iox::outbox::<T>(node, ns, hop)?,
        hop,
        cap,
    ))
}

/// One end of the telepass paths: a node `name`, the runtime's lanes (`rx`
/// of `rx_hop`, `tx` on `tx_hop`, each with `cap` sequence numbers) and
/// the event ports of an evented
/// `kind` (notifier on `ev_tx`, listener on `ev_rx`).
struct LaneEnd<Rx: Wire, Tx: Wire> {
    rx: LaneRx<Rx>,
    tx: LaneTx<Tx>,
    ev: Option<(Notifier<ipc::Service>, Listener<ipc::Service>)>,
    node: Node<ipc::Service>,
}

fn lane_end<Rx: Wire, Tx: Wire>(
    kind: PathKind,
    ns: &str,
    name: &str,
    (rx_hop, tx_hop): (Hop, Hop),
    cap: u64,
    (ev_tx, ev_rx): (&str, &str),
) -> Result<LaneEnd<Rx, Tx>> {
    let node = make_node(ns, name)?;
    Ok(LaneEnd {
        rx: rx_lane(&node, ns, rx_hop, cap)?,
        tx: tx_lane(&node, ns, tx_hop, cap)?,
        ev: evented_ports(
            kind,
            &node,
            &service_name(ns, ev_tx),
            &service_name(ns, ev_rx),
        )?,
        node,
    })
}

/// What one drain of `rx` accepted (the newest) and the time the lane read
/// when it came.
fn drain_stamped<T: Wire>(rx: &mut LaneRx<T>) -> Result<Option<(T, u64)>> {
    let (mut got, mut t_rx) = (None, 0);
    rx.drain_with(
        || {
            t_rx = now_ns();
            t_rx
        },
        |v| got = Some(v),
    );
    Ok(got.map(|v| (v, t_rx)))
}

type SamplePorts<Tx, Rx> = (
    iceoryx2::port::publisher::Publisher<ipc::Service, Tx, ()>,
    iceoryx2::port::subscriber::Subscriber<ipc::Service, Rx, ()>,
);

/// The typed samples' services without the runtime's lanes: a publisher on
/// `tx` and a subscriber of `rx`.
fn sample_ports<Tx: Wire, Rx: Wire>(
    node: &Node<ipc::Service>,
    ns: &str,
    tx: Hop,
    rx: Hop,
) -> Result<SamplePorts<Tx, Rx>> {
    let qos = &protocol::ServiceQos::DATA;
    Ok((
        protocol::open_publisher::<Tx>(node, ns, tx.service(), qos)?,
        protocol::open_subscriber::<Rx>(node, ns, rx.service(), qos)?,
    ))
}

/// The newest of the samples queued in `sub`, if any, receiving until it
/// is empty as a loop's drain does (the runtime's lanes too): the closing
/// empty receive is what a loop pays to know it holds the newest.
fn drain_sample<T: Copy + std::fmt::Debug + iceoryx2::prelude::ZeroCopySend>(
    sub: &iceoryx2::port::subscriber::Subscriber<ipc::Service, T, ()>,
) -> Result<Option<T>> {
    let mut newest = None;
    while let Some(v) = recv_sample(sub)? {
        newest = Some(v);
    }
    Ok(newest)
}

/// One sample from `sub`, if any.
fn recv_sample<T: Copy + std::fmt::Debug + iceoryx2::prelude::ZeroCopySend>(
    sub: &iceoryx2::port::subscriber::Subscriber<ipc::Service, T, ()>,
) -> Result<Option<T>> {
    match sub.receive() {
        Ok(Some(s)) => Ok(Some(*s.payload())),
        Ok(None) => Ok(None),
        Err(e) => Err(anyhow!("receive: {e:?}")),
    }
}

// ---------------------------------------------------------------- echo side

/// The echo peer of one path, as the ping started it.
struct EchoPeer {
    ns: String,
    rounds: usize,
    applied: rt::RtApplied,
}

impl EchoPeer {
    /// Reads the ping's environment, then pins and raises the echo.
    fn from_env() -> Result<Self> {
        let ns = std::env::var(NS_ENV).context("namespace env")?;
        let rounds: usize = std::env::var(ROUNDS_ENV)
            .context("rounds env")?
            .parse()
            .context("rounds")?;
        widen_affinity();
        let applied = apply_rt(ECHO_CORE);
        for w in &applied.not_applied {
            eprintln!("echo: not applied: {w}");
        }
        Ok(Self {
            ns,
            rounds,
            applied,
        })
    }

    /// Tells the ping the echo's ports are up: `ready<TAB>sched<TAB>extra`.
    fn ready(&self, extra: &str) {
        let applied = &self.applied;
        println!(
            "ready\t{}\t{extra}",
            bench::describe_rt(&applied.policy, applied.priority, applied.core)
        );
    }

    /// The telepass paths (polled or evented): the runtime's lanes.
    fn telepass(&self, kind: PathKind) -> Result<()> {
        let (ns, rounds) = (self.ns.as_str(), self.rounds);
        // The runtime's own receive and send paths (the shim's hops):
        // drain → count → validate → accept; publish → count → mark.
        let LaneEnd {
            mut rx,
            mut tx,
            ev,
            node: _node,
        } = lane_end::<CommandSample, FeedbackSample>(
            kind,
            ns,
            "ipc_echo",
            (Hop::MasterToShim, Hop::ShimToMaster),
            rounds as u64 + 1024,
            (EV_PONG, EV_PING),
        )?;
        self.ready("");
        let mut take = || drain_stamped(&mut rx);
        for _ in 0..rounds {
            let (cmd, t_rx) = match &ev {
                Some((_, l)) => wait_event(l, &mut take)?,
                None => poll(&mut take)?,
            };
            let mut fb = FeedbackSample {
                f_s_lbf: 1.0,
                x_a_rad: cmd.x_m_rad,
                x_sc_rad: cmd.x_m_rad,
                shim_rx_ns: t_rx,
                // Bench use of the field: the forward leg's measured delay.
                requested_delay_ns: t_rx.saturating_sub(cmd.t_send_ns),
                pc_mode: cmd.pc_mode,
                ..FeedbackSample::default()
            };
            fb.stamp_send(cmd.seq, now_ns(), 0);
            if !tx.send(fb) {
                bail!("echo: feedback publish refused");
            }
            if let Some((n, _)) = &ev {
                notify(n)?;
            }
        }
        if rx.rejected() > 0 {
            bail!("echo: {} commands rejected by validation", rx.rejected());
        }
        Ok(())
    }

    /// The same samples and services, without the runtime's lanes.
    fn iox_samples(&self, kind: PathKind) -> Result<()> {
        let ns = self.ns.as_str();
        let drain = kind == PathKind::IoxSamplesDrain;
        let node = make_node(ns, "ipc_echo")?;
        let (publ, sub) = sample_ports::<FeedbackSample, CommandSample>(
            &node,
            ns,
            Hop::ShimToMaster,
            Hop::MasterToShim,
        )?;
        self.ready("");
        let mut take = || {
            let got = if drain {
                drain_sample(&sub)?
            } else {
                recv_sample(&sub)?
            };
            Ok(got.map(|c| (c, now_ns())))
        };
        for _ in 0..self.rounds {
            let (cmd, t_rx) = poll(&mut take)?;
            let fb = FeedbackSample {
                seq: cmd.seq,
                t_send_ns: now_ns(),
                shim_rx_ns: t_rx,
                requested_delay_ns: t_rx.saturating_sub(cmd.t_send_ns),
                ..FeedbackSample::default()
            };
            if !protocol::publish(&publ, fb) {
                bail!("echo: feedback publish refused");
            }
        }
        Ok(())
    }

    /// Bare iceoryx2 with a `u64`, polled or evented.
    fn iox(&self, kind: PathKind) -> Result<()> {
        let node = bare_node(&self.ns, "ipc_echo")?;
        let (p, s) = bare_ports(&node, IOX_PONG, IOX_PING)?;
        let ev = evented_ports(kind, &node, EV_PONG, EV_PING)?;
        self.ready("");
        let take = || -> Result<Option<(u64, u64)>> { Ok(recv_sample(&s)?.map(|v| (v, now_ns()))) };
        let mut take = take;
        for _ in 0..self.rounds {
            let (t_tx, t_rx) = match &ev {
                Some((_, l)) => wait_event(l, &mut take)?,
                None => poll(&mut take)?,
            };
            send_u64(&p, t_rx.saturating_sub(t_tx))?;
            if let Some((n, _)) = &ev {
                notify(n)?;
            }
        }
        Ok(())
    }

    /// UDP on loopback; the echo's port goes to the ping in the ready line.
    fn udp(&self) -> Result<()> {
        let sock = std::net::UdpSocket::bind("127.0.0.1:0")?;
        sock.set_read_timeout(Some(PEER_TIMEOUT))?;
        self.ready(&sock.local_addr()?.port().to_string());
        let mut buf = [0u8; 8];
        for _ in 0..self.rounds {
            let (n, from) = sock.recv_from(&mut buf)?;
            let t_rx = now_ns();
            if n != 8 {
                bail!("udp echo: {n}-byte datagram");
            }
            let d = t_rx.saturating_sub(u64::from_le_bytes(buf));
            sock.send_to(&d.to_le_bytes(), from)?;
        }
        Ok(())
    }

    /// A Unix datagram socket pair in the temp directory.
    fn unix(&self) -> Result<()> {
        let (ping_path, echo_path) = sock_paths(&std::env::var(SOCK_ENV).context("sock env")?);
        let _ = std::fs::remove_file(&echo_path);
        let sock = UnixDatagram::bind(&echo_path)?;
        sock.connect(&ping_path)?;
        sock.set_read_timeout(Some(PEER_TIMEOUT))?;
        self.ready("");
        let mut buf = [0u8; 8];
        for _ in 0..self.rounds {
            let n = sock.recv(&mut buf)?;
            let t_rx = now_ns();
            if n != 8 {
                bail!("unix echo: {n}-byte datagram");
            }
            let d = t_rx.saturating_sub(u64::from_le_bytes(buf));
            sock.send(&d.to_le_bytes())?;
        }
        let _ = std::fs::remove_file(&echo_path);
        Ok(())
    }
}

fn echo_main(kind: PathKind) -> Result<()> {
    let echo = EchoPeer::from_env()?;
    match kind {
        PathKind::Telepass | PathKind::TelepassEvent => echo.telepass(kind),
        PathKind::IoxSamples | PathKind::IoxSamplesDrain => echo.iox_samples(kind),
        PathKind::Iox | PathKind::IoxEvent => echo.iox(kind),
        PathKind::Udp => echo.udp(),
        PathKind::Unix => echo.unix(),
    }
}

// ---------------------------------------------------------------- ping side

struct Measured {
    kind: PathKind,
    rtt: LatencyHistogram,
    one_way: LatencyHistogram,
    rejected: u64,
    mismatched: u64,
    echo_rt: String,
    wall_s: f64,
}

impl Measured {
    fn merge(&mut self, other: &Measured) {
        self.rtt.merge(&other.rtt);
        self.one_way.merge(&other.one_way);
        self.rejected += other.rejected;
        self.mismatched += other.mismatched;
        self.wall_s += other.wall_s;
    }
}

/// Records after `warmup` rounds: RTT from the ping's clock, one-way as sent back.
struct Recorder {
    warmup: usize,
    round: usize,
    rtt: LatencyHistogram,
    one_way: LatencyHistogram,
}

impl Recorder {
    fn new(kind: PathKind, warmup: usize) -> Result<Self> {
        Ok(Self {
            warmup,
            round: 0,
            rtt: LatencyHistogram::new(&format!("{}_rtt", kind.name()), HIST_MAX_NS)?,
            one_way: LatencyHistogram::new(&format!("{}_one_way", kind.name()), HIST_MAX_NS)?,
        })
    }

    #[inline]
    fn record(&mut self, rtt_ns: u64, one_way_ns: u64) {
        if self.round >= self.warmup {
            self.rtt.record(rtt_ns);
            self.one_way.record(one_way_ns);
        }
        self.round += 1;
    }
}

struct Peer {
    child: Child,
    echo_rt: String,
    extra: String,
}

fn spawn_echo(kind: PathKind, ns: &str, rounds: usize) -> Result<Peer> {
    let mut child = Command::new(std::env::current_exe()?)
        .env(ECHO_ENV, kind.name())
        .env(NS_ENV, ns)
        .env(SOCK_ENV, ns)
        .env(ROUNDS_ENV, rounds.to_string())
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .context("spawning the echo peer")?;
    let out = child.stdout.take().context("echo stdout")?;
    let mut line = String::new();
    BufReader::new(out).read_line(&mut line)?;
    let mut it = line.trim_end().split('\t');
    if it.next() != Some("ready") {
        let _ = child.kill();
        let _ = child.wait();
        bail!("echo peer for {} did not become ready", kind.name());
    }
    let echo_rt = it.next().unwrap_or_default().to_owned();
    let extra = it.next().unwrap_or_default().to_owned();
    Ok(Peer {
        child,
        echo_rt,
        extra,
    })
}

fn finish_peer(mut peer: Peer) -> Result<String> {
    let status = peer.child.wait()?;
    if !status.success() {
        bail!("echo peer exited with {status}");
    }
    Ok(peer.echo_rt)
}

/// What a path's ping loop counted beside its histograms.
struct PingEnd {
    echo_rt: String,
    rejected: u64,
    mismatched: u64,
}

impl PingEnd {
    fn new(echo_rt: String, rejected: u64, mismatched: u64) -> Self {
        Self {
            echo_rt,
            rejected,
            mismatched,
        }
    }
}

fn measure(kind: PathKind, ns: &str, n: usize) -> Result<Measured> {
    let warmup = (n / 10).max(100);
    let total = n + warmup;
    let mut rec = Recorder::new(kind, warmup)?;
    let started = std::time::Instant::now();
    let end = match kind {
        PathKind::Telepass | PathKind::TelepassEvent => ping_telepass(kind, ns, total, &mut rec)?,
        PathKind::IoxSamples | PathKind::IoxSamplesDrain => {
            ping_iox_samples(kind, ns, total, &mut rec)?
        }
        PathKind::Iox | PathKind::IoxEvent => ping_iox(kind, ns, total, &mut rec)?,
        PathKind::Udp => ping_udp(kind, ns, total, &mut rec)?,
        PathKind::Unix => ping_unix(kind, ns, total, &mut rec)?,
    };
    Ok(Measured {
        kind,
        rtt: rec.rtt,
        one_way: rec.one_way,
        rejected: end.rejected,
        mismatched: end.mismatched,
        echo_rt: end.echo_rt,
        wall_s: started.elapsed().as_secs_f64(),
    })
}

/// The telepass paths (polled or evented): the runtime's lanes.
fn ping_telepass(kind: PathKind, ns: &str, total: usize, rec: &mut Recorder) -> Result<PingEnd> {
    let mut mismatched = 0u64;
    // The master's side of the runtime: its send path and its receive path.
    let LaneEnd {
        mut rx,
        mut tx,
        ev,
        node: _node,
    } = lane_end::<FeedbackSample, CommandSample>(
        kind,
        ns,
        "ipc_ping",
        (Hop::ShimToMaster, Hop::MasterToShim),
        total as u64 + 1024,
        (EV_PING, EV_PONG),
    )?;
    let peer = spawn_echo(kind, ns, total)?;
    for seq in 1..=total as u64 {
        let t_tx = now_ns();
        let mut cmd = CommandSample {
            x_m_rad: 0.1,
            v_m_rad_s: -0.5,
            pc_mode: WirePcMode::Ptdpc.to_wire(),
            ..CommandSample::default()
        };
        cmd.stamp_send(seq, t_tx, 0);
        if !tx.send(cmd) {
            bail!("command publish refused");
        }
        // The receive time is the one the lane read when the sample came.
        let mut take = || drain_stamped(&mut rx);
        let (fb, t_rx) = match &ev {
            Some((notifier, listener)) => {
                notify(notifier)?;
                wait_event(listener, &mut take)?
            }
            None => poll(&mut take)?,
        };
        if fb.seq != seq {
            mismatched += 1;
        }
        rec.record(t_rx - t_tx, fb.requested_delay_ns);
    }
    let rejected = rx.rejected();
    Ok(PingEnd::new(finish_peer(peer)?, rejected, mismatched))
}

/// The same samples and services, without the runtime's lanes.
fn ping_iox_samples(kind: PathKind, ns: &str, total: usize, rec: &mut Recorder) -> Result<PingEnd> {
    let mut mismatched = 0u64;
    let node = make_node(ns, "ipc_ping")?;
    let (publ, sub) = sample_ports::<CommandSample, FeedbackSample>(
        &node,
        ns,
        Hop::MasterToShim,
        Hop::ShimToMaster,
    )?;
    let peer = spawn_echo(kind, ns, total)?;
    let drain = kind == PathKind::IoxSamplesDrain;
    let mut take = || {
        if drain {
            drain_sample(&sub)
        } else {
            recv_sample(&sub)
        }
    };
    for seq in 1..=total as u64 {
        let t_tx = now_ns();
        let cmd = CommandSample {
            seq,
            t_send_ns: t_tx,
            x_m_rad: 0.1,
            pc_mode: WirePcMode::Ptdpc.to_wire(),
            ..CommandSample::default()
        };
        if !protocol::publish(&publ, cmd) {
            bail!("command publish refused");
        }
        let fb = poll(&mut take)?;
        let t_rx = now_ns();
        if fb.seq != seq {
            mismatched += 1;
        }
        rec.record(t_rx - t_tx, fb.requested_delay_ns);
    }
    Ok(PingEnd::new(finish_peer(peer)?, 0, mismatched))
}

/// Bare iceoryx2 with a `u64`, polled or evented.
fn ping_iox(kind: PathKind, ns: &str, total: usize, rec: &mut Recorder) -> Result<PingEnd> {
    let node = bare_node(ns, "ipc_ping")?;
    let (p, s) = bare_ports(&node, IOX_PING, IOX_PONG)?;
    let ev = evented_ports(kind, &node, EV_PING, EV_PONG)?;
    let peer = spawn_echo(kind, ns, total)?;
    let mut take = || recv_sample(&s);
    for _ in 0..total {
        let t_tx = now_ns();
        send_u64(&p, t_tx)?;
        let one_way = match &ev {
            Some((notifier, listener)) => {
                notify(notifier)?;
                wait_event(listener, &mut take)?
            }
            None => poll(&mut take)?,
        };
        let t_rx = now_ns();
        rec.record(t_rx - t_tx, one_way);
    }
    Ok(PingEnd::new(finish_peer(peer)?, 0, 0))
}

/// UDP on loopback, to the port the echo announced.
fn ping_udp(kind: PathKind, ns: &str, total: usize, rec: &mut Recorder) -> Result<PingEnd> {
    let sock = std::net::UdpSocket::bind("127.0.0.1:0")?;
    sock.set_read_timeout(Some(PEER_TIMEOUT))?;
    let peer = spawn_echo(kind, ns, total)?;
    sock.connect(format!("127.0.0.1:{}", peer.extra))?;
    let mut buf = [0u8; 8];
    for _ in 0..total {
        let t_tx = now_ns();
        sock.send(&t_tx.to_le_bytes())?;
        let got = sock.recv(&mut buf)?;
        let t_rx = now_ns();
        if got != 8 {
            bail!("udp: {got}-byte reply");
        }
        rec.record(t_rx - t_tx, u64::from_le_bytes(buf));
    }
    Ok(PingEnd::new(finish_peer(peer)?, 0, 0))
}

/// A Unix datagram socket pair in the temp directory.
fn ping_unix(kind: PathKind, ns: &str, total: usize, rec: &mut Recorder) -> Result<PingEnd> {
    let (ping_path, echo_path) = sock_paths(ns);
    let _ = std::fs::remove_file(&ping_path);
    let sock = UnixDatagram::bind(&ping_path)?;
    sock.set_read_timeout(Some(PEER_TIMEOUT))?;
    let peer = spawn_echo(kind, ns, total)?;
    sock.connect(&echo_path)?;
    let mut buf = [0u8; 8];
    for _ in 0..total {
        let t_tx = now_ns();
        sock.send(&t_tx.to_le_bytes())?;
        let got = sock.recv(&mut buf)?;
        let t_rx = now_ns();
        if got != 8 {
            bail!("unix: {got}-byte reply");
        }
        rec.record(t_rx - t_tx, u64::from_le_bytes(buf));
    }
    let r = finish_peer(peer);
    let _ = std::fs::remove_file(&ping_path);
    Ok(PingEnd::new(r?, 0, 0))
}

// ---------------------------------------------------------------- report

#[derive(Debug, Clone, Copy, Default)]
struct Pcts {
    p50: u64,
    p99: u64,
    p999: u64,
    max: u64,
}

fn pcts(h: &LatencyHistogram) -> Pcts {
    let h = h.histogram();
    Pcts {
        p50: h.value_at_quantile(0.5),
        p99: h.value_at_quantile(0.99),
        p999: h.value_at_quantile(0.999),
        max: h.max(),
    }
}

fn pcts_json(p: &Pcts) -> serde_json::Value {
    serde_json::json!({ "p50": p.p50, "p99": p.p99, "p999": p.p999, "max": p.max })
}

fn ratio(a: u64, b: u64) -> f64 {
    if b == 0 {
        f64::NAN
    } else {
        a as f64 / b as f64
    }
}

fn us(ns: u64) -> String {
    format!("{:.2}", ns as f64 / 1e3)
}

/// Removes every iceoryx2 file of this run's two prefixes (all peers have
/// exited, so nothing of another run can match) and returns how many were
/// left behind by the processes themselves.
fn cleanup(ns: &str) -> Result<Vec<String>> {
    let _ = protocol::cleanup_dead_nodes(ns);
    let bare = bare_config(ns)?;
    let _ = Node::<ipc::Service>::list(&bare, |s| {
        if let NodeState::Dead(v) = s {
            let _ = v.try_remove_stale_resources();
        }
        CallbackProgression::Continue
    });
    let prefixes = [namespace_prefix(ns)?, format!("tpbare_{ns}_")];
    let mut left = Vec::new();
    fn walk(dir: &Path, prefixes: &[String], left: &mut Vec<String>) {
        let Ok(rd) = std::fs::read_dir(dir) else {
            return;
        };
        for e in rd.flatten() {
            let p = e.path();
            if p.is_dir() {
                walk(&p, prefixes, left);
            } else if let Some(name) = p.file_name().and_then(|n| n.to_str())
                && prefixes.iter().any(|pre| name.starts_with(pre.as_str()))
            {
                left.push(p.display().to_string());
                let _ = std::fs::remove_file(&p);
            }
        }
    }
    walk(Path::new("/dev/shm"), &prefixes, &mut left);
    walk(Path::new("/tmp/iceoryx2"), &prefixes, &mut left);
    Ok(left)
}

fn ping_main(quick: bool) -> Result<()> {
    let ns = format!("tp_ipc_bench_{}", std::process::id());
    let ping_rt = set_up_ping(quick);
    let (results, failed) = run_passes(&ns, quick);
    let left = cleanup(&ns)?;

    print_header();
    let dir = bench::out_dir()?;
    let start = SystemTime::now();
    let (paths, ratios) = report_paths(&results, &dir, start)?;
    print_irregular(&results);
    let targets = check_targets(&results);
    println!(
        "iceoryx2 files left behind by the run (removed now): {}",
        left.len()
    );
    for f in &left {
        println!("  {f}");
    }

    let json = serde_json::json!({
        "bench": "ipc_latency",
        "quick": quick,
        "paths": paths,
        "ratios": ratios,
        "ratio_basis": "path / telepass, round-trip percentiles",
        "targets": targets,
        "one_way": "echo receive time minus ping send stamp, CLOCK_MONOTONIC, ping→echo leg",
        "failed": failed,
        "iceoryx2_files_left": left,
        "machine": bench::machine(serde_json::json!({"ping_core": PING_CORE, "echo_core": ECHO_CORE, "ping_sched": &ping_rt})),
        "date": bench::utc_now(),
    });
    let out = dir.join("ipc_latency.json");
    std::fs::write(&out, serde_json::to_string_pretty(&json)?)?;
    println!("wrote {} and ipc_latency_<path>.hlog", out.display());
    if !failed.is_empty() {
        bail!("paths failed: {}", failed.join(", "));
    }
    Ok(())
}

/// Pins and raises the ping, says what it will measure; returns its
/// scheduling as applied.
fn set_up_ping(quick: bool) -> String {
    let applied = apply_rt(PING_CORE);
    let ping_rt = bench::describe_rt(&applied.policy, applied.priority, applied.core);
    println!(
        "ipc_latency: {} round trips per busy path, {} per blocking path, in {PASSES} alternated \
         blocks (warm-up +10 % each)",
        PathKind::Telepass.rounds(quick),
        PathKind::Udp.rounds(quick)
    );
    println!("ping: {ping_rt}");
    for w in &applied.not_applied {
        println!("  not applied: {w}");
    }
    ping_rt
}

/// Every path in [`PASSES`] alternated blocks, merged per path; a path
/// that fails once is dropped (and named in the second list).
fn run_passes(ns: &str, quick: bool) -> (Vec<Measured>, Vec<&'static str>) {
    // Paths alternate in PASSES blocks so a drift of the machine (other load,
    // frequency, cache state) spreads over all of them instead of biasing the
    // ratios against whichever path ran first.
    let mut results: Vec<Measured> = Vec::new();
    let mut failed: Vec<&str> = Vec::new();
    for _ in 0..PASSES {
        for kind in PathKind::ALL {
            if failed.contains(&kind.name()) {
                continue;
            }
            match measure(kind, ns, kind.rounds(quick) / PASSES) {
                Ok(m) => match results.iter_mut().find(|r| r.kind == kind) {
                    Some(acc) => acc.merge(&m),
                    None => results.push(m),
                },
                Err(e) => {
                    eprintln!("{}: FAILED: {e:#}", kind.name());
                    failed.push(kind.name());
                }
            }
        }
    }
    results.retain(|m| !failed.contains(&m.kind.name()));
    (results, failed)
}

/// The round-trip percentiles of path `k`, if it ran.
fn rtt_of(results: &[Measured], k: PathKind) -> Option<Pcts> {
    results.iter().find(|m| m.kind == k).map(|m| pcts(&m.rtt))
}

fn print_header() {
    println!(
        "\n{:<20} {:>7} | {:>8} {:>8} {:>8} {:>9} | {:>8} {:>8} {:>8} {:>9} | {:>7} {:>7}",
        "path (µs)",
        "n",
        "rtt p50",
        "p99",
        "p99.9",
        "max",
        "1way p50",
        "p99",
        "p99.9",
        "max",
        "×tp p50",
        "×tp p99"
    );
}

type JsonMap = serde_json::Map<String, serde_json::Value>;

/// One table row, one JSON entry (and its ratios to `telepass`) and one
/// `.hlog` per path.
fn report_paths(results: &[Measured], dir: &Path, start: SystemTime) -> Result<(JsonMap, JsonMap)> {
    let base = rtt_of(results, PathKind::Telepass).unwrap_or_default();
    let mut paths = serde_json::Map::new();
    let mut ratios = serde_json::Map::new();
    for m in results {
        let (r, o) = (pcts(&m.rtt), pcts(&m.one_way));
        let (q50, q99) = (ratio(r.p50, base.p50), ratio(r.p99, base.p99));
        println!(
            "{:<20} {:>7} | {:>8} {:>8} {:>8} {:>9} | {:>8} {:>8} {:>8} {:>9} | {:>7.2} {:>7.2}",
            m.kind.name(),
            m.rtt.count(),
            us(r.p50),
            us(r.p99),
            us(r.p999),
            us(r.max),
            us(o.p50),
            us(o.p99),
            us(o.p999),
            us(o.max),
            q50,
            q99
        );
        paths.insert(
            m.kind.name().into(),
            serde_json::json!({
                "rtt_ns": pcts_json(&r),
                "one_way_ns": pcts_json(&o),
                "samples": m.rtt.count(),
                "saturated": m.rtt.saturated() + m.one_way.saturated(),
                "rejected": m.rejected,
                "seq_mismatched": m.mismatched,
                "echo_sched": m.echo_rt,
                "wall_s": m.wall_s,
            }),
        );
        ratios.insert(
            m.kind.name().into(),
            serde_json::json!({ "p50": q50, "p99": q99 }),
        );
        let mut w = HlogWriter::new(
            dir.join(format!("ipc_latency_{}.hlog", m.kind.name())),
            start,
        )?;
        w.write_interval(&m.rtt, 0.0, m.wall_s, Some("rtt"))?;
        w.write_interval(&m.one_way, 0.0, m.wall_s, Some("one_way"))?;
        w.flush()?;
    }
    Ok((paths, ratios))
}

/// Paths whose samples the validator refused or that came out of sequence.
fn print_irregular(results: &[Measured]) {
    for m in results.iter().filter(|m| m.rejected + m.mismatched > 0) {
        println!(
            "{}: {} rejected by the validator, {} out of sequence",
            m.kind.name(),
            m.rejected,
            m.mismatched
        );
    }
}

/// Targets (figures, not assertions): the typed path's p99 within 10 % of
/// bare iceoryx2, ≥ 5× faster than UDP. `iceoryx2_samples` (the same
/// samples and services without the runtime's lanes) splits the gap into
/// what the payload size costs and what the runtime's code costs.
fn check_targets(results: &[Measured]) -> JsonMap {
    let by = |k: PathKind| rtt_of(results, k);
    let mut targets = serde_json::Map::new();
    println!("\ntargets:");
    for (tp, iox, limit) in [
        (PathKind::Telepass, PathKind::Iox, 1.10),
        (PathKind::Telepass, PathKind::IoxSamples, 1.10),
        (PathKind::Telepass, PathKind::IoxSamplesDrain, 1.10),
        (PathKind::IoxSamplesDrain, PathKind::IoxSamples, f64::NAN),
        (PathKind::IoxSamples, PathKind::Iox, f64::NAN),
        (PathKind::TelepassEvent, PathKind::IoxEvent, 1.10),
    ] {
        if let (Some(a), Some(b)) = (by(tp), by(iox)) {
            let (r50, r99) = (ratio(a.p50, b.p50), ratio(a.p99, b.p99));
            let met = r99 <= limit;
            let verdict = if limit.is_nan() {
                "(decomposition, no target)".to_string()
            } else {
                format!(
                    "(target p99 ≤ {limit:.2}) → {}",
                    if met { "met" } else { "NOT met" }
                )
            };
            println!(
                "  {} vs {}: p50 ×{r50:.3}, p99 ×{r99:.3} {verdict}",
                tp.name(),
                iox.name(),
            );
            targets.insert(
                format!("{}_vs_{}", tp.name(), iox.name()),
                serde_json::json!({ "p50_ratio": r50, "p99_ratio": r99, "limit_p99": (!limit.is_nan()).then_some(limit), "met": (!limit.is_nan()).then_some(met) }),
            );
        }
    }
    for tp in [PathKind::Telepass, PathKind::TelepassEvent] {
        if let (Some(a), Some(u)) = (by(tp), by(PathKind::Udp)) {
            let (s50, s99) = (ratio(u.p50, a.p50), ratio(u.p99, a.p99));
            let met = s50 >= 5.0 && s99 >= 5.0;
            println!(
                "  {} vs udp_loopback: {s50:.1}× faster at p50, {s99:.1}× at p99 (target ≥ 5×) → {}",
                tp.name(),
                if met { "met" } else { "NOT met" }
            );
            targets.insert(
                format!("{}_5x_faster_than_udp_loopback", tp.name()),
                serde_json::json!({ "p50_speedup": s50, "p99_speedup": s99, "met": met }),
            );
        }
    }
    targets
}

fn main() {
    let r = match std::env::var(ECHO_ENV) {
        Ok(name) => match PathKind::from_name(&name) {
            Some(kind) => echo_main(kind),
            None => Err(anyhow!("unknown path {name:?}")),
        },
        Err(_) => ping_main(std::env::args().any(|a| a == "--quick")),
    };
    if let Err(e) = r {
        eprintln!("ipc_latency: {e:#}");
        std::process::exit(1);
    }
}
