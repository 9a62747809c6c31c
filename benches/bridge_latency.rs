//! Round trip master → slave → master across two emulated hosts (network
//! namespaces with their own /dev/shm and iceoryx2 root, joined by a veth
//! pair: `testkit::hosts`), four ways, in alternated blocks:
//! - `bridge`: telepass's command and feedback services (`CommandSample` on
//!   `command/master_to_slave`, `FeedbackSample` v2 back on
//!   `feedback/slave_to_master`) between host A and host B, carried by one
//!   `telepass bridge` on each host over TCP on the veth;
//! - `shm`: the same services and samples, ping and echo both on host A
//!   (shared memory only, no bridge);
//! - `udp`: a datagram of each sample's size on the same veth;
//! - `zenoh`: Zenoh alone, a publisher/subscriber ping-pong with the same
//!   zenoh crate, session configuration (`bridge::zconfig`, the same TLS
//!   setting: none here) and per-sample options (`bridge::frame_qos`) as
//!   the bridges, on the same veth: what the bridges cannot go below; and
//!   twice more on Zenoh's default transport (a writer task per link,
//!   batching, priorities) instead of the low-latency one the bridges use,
//!   with and without `express` frames, to show what the choice gives.
//!   Zenoh alone runs at the bridges' nice value (−10), as their Zenoh
//!   threads do.
//!
//! The ping (the "master", host A) sends a command stamped on its clock;
//! the echo (the "slave") answers at once with a feedback sample that
//! echoes the command's `seq` and send stamp (`cmd_seq`, `cmd_t_send_ns`),
//! so the round trip is measured on the ping's clock alone, as the master
//! measures it. Both sides poll the same way on every path: try to
//! receive, else sleep 20 µs (timer slack 1 ns); SCHED_OTHER, not pinned
//! (a 2-core machine also runs the bridges and Zenoh's threads). On the
//! iceoryx2 paths they publish as the runtime does (`runtime::iox`): on the
//! bridge path each publish also notifies the bridge's wake, and the ping
//! times its publish calls, so the notification's cost on a loop shows as
//! the bridge path's publish time against the shm path's.
//!
//! Besides the blocks: each bridge's CPU time per second (from
//! `/proc/PID/stat`, utime + stime of all its threads) idle, and while a
//! ping at 1 kHz crosses both ways (commands and feedback at 1 kHz), with
//! the replies lost and the frames the bridges reported dropped.
//!
//! Prints p50, p99, p99.9 and max per path, the targets (bridge p50 and
//! p99 within 2× UDP's, p99.9 within 2 ms) and the distance to Zenoh
//! alone; writes `target/telepass-bench/bridge_latency.json`. Needs root
//! (namespaces, veth, mounts); without it, says so and exits.
//!
//! `cargo bench --bench bridge_latency` (`-- --quick`: 5× fewer rounds).

use std::io::{BufRead, BufReader};
use std::net::UdpSocket;
use std::path::Path;
use std::process::{Child, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, anyhow, bail};
use bridge::zenoh::{self, Wait};
use protocol::{CommandSample, FeedbackSample, Hop, make_node};
use rt::LatencyHistogram;
use runtime::iox::{IoxInbox, IoxOutbox};
use runtime::port::{Inbox, Outbox};
use testkit::bench;
use testkit::hosts::{self, Bridges, Host, Hosts};

const ROLE_ENV: &str = "TELEPASS_BL_ROLE";
const PATH_ENV: &str = "TELEPASS_BL_PATH";
const NS_ENV: &str = "TELEPASS_BL_NS";
const ROUNDS_ENV: &str = "TELEPASS_BL_ROUNDS";
const ADDR_ENV: &str = "TELEPASS_BL_ADDR";
/// The bridges' nice value, which Zenoh alone runs at too.
const NICE_ENV: &str = "TELEPASS_BL_NICE";
/// Set: the ping sends at this rate instead of as fast as replies come.
const RATE_ENV: &str = "TELEPASS_BL_RATE_HZ";
/// UDP port of the echo.
const UDP_PORT: u16 = 7450;
/// Zenoh ports of the zenoh-alone echoes (the bridges use hosts::PORT).
const ZENOH_PORTS: [u16; 3] = [7448, 7449, 7451];
const PING_KEY: &str = "telepass/bench/ping";
const PONG_KEY: &str = "telepass/bench/pong";
/// The ping's last command: the echo stops.
const STOP: u64 = u64::MAX;
/// Blocks per path, alternated.
const PASSES: usize = 3;
const ROUNDS: usize = 6_000;
/// The 1 kHz block: commands and replies each way at this rate.
const RATE_HZ: u64 = 1000;
const RATE_S: u64 = 10;
/// How long the idle bridges' CPU is measured.
const IDLE_S: u64 = 5;
/// A reply slower than this is lost: the path fails.
const REPLY_TIMEOUT: Duration = Duration::from_secs(5);
/// The path must answer within this after the echo is up (discovery).
const CONNECT_TIMEOUT: Duration = Duration::from_secs(30);
const POLL_SLEEP: Duration = Duration::from_micros(20);
const HIST_MAX_NS: u64 = 10_000_000_000;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum PathKind {
    Bridge,
    Shm,
    Udp,
    Zenoh,
    /// Zenoh alone over its default transport (a writer task per link,
    /// priorities), not the low-latency one the bridges use.
    ZenohDefault,
    /// The same with `express` frames (not batched).
    ZenohExpress,
}

names::names!(PathKind {
    Bridge => "bridge",
    Shm => "shm",
    Udp => "udp",
    Zenoh => "zenoh",
    ZenohDefault => "zenoh_default_transport",
    ZenohExpress => "zenoh_default_transport_express",
});

impl PathKind {
    fn label(self) -> &'static str {
        match self {
            PathKind::Bridge => "bridge (Zenoh/TCP, veth)",
            PathKind::Shm => "shared memory (one host)",
            PathKind::Udp => "UDP (veth)",
            PathKind::Zenoh => "Zenoh alone (TCP, veth)",
            PathKind::ZenohDefault => "(Zenoh alone, Zenoh's default transport)",
            PathKind::ZenohExpress => "(Zenoh alone, default transport, express frames)",
        }
    }

    fn zenoh_port(self) -> u16 {
        match self {
            PathKind::ZenohDefault => ZENOH_PORTS[1],
            PathKind::ZenohExpress => ZENOH_PORTS[2],
            _ => ZENOH_PORTS[0],
        }
    }
}

fn env(key: &str) -> Result<String> {
    std::env::var(key).with_context(|| format!("{key} not set"))
}

/// The calling thread's CPU time (ns): what a call costs the loop itself,
/// without the time the scheduler gave another thread meanwhile (the
/// bridge, woken by the notification, at nice −10, may preempt a
/// SCHED_OTHER ping; it would not preempt a SCHED_FIFO loop).
fn thread_cpu_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes into the live timespec it is given.
    unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// Sleep as asked, not the default 50 µs later.
fn tight_timer() {
    // SAFETY: prctl(PR_SET_TIMERSLACK) takes plain integers.
    unsafe { libc::prctl(libc::PR_SET_TIMERSLACK, 1_u64, 0_u64, 0_u64, 0_u64) };
}

/// Polls `f` until it yields, sleeping between tries; None after `within`.
fn poll<T>(within: Duration, mut f: impl FnMut() -> Result<Option<T>>) -> Result<Option<T>> {
    let deadline = rt::now_ns() + within.as_nanos() as u64;
    loop {
        if let Some(v) = f()? {
            return Ok(Some(v));
        }
        if rt::now_ns() > deadline {
            return Ok(None);
        }
        std::thread::sleep(POLL_SLEEP);
    }
}

/// Seq and stamp in the first 16 bytes of a datagram or Zenoh payload.
fn encode(seq: u64, t_ns: u64, buf: &mut [u8]) {
    buf[..8].copy_from_slice(&seq.to_le_bytes());
    buf[8..16].copy_from_slice(&t_ns.to_le_bytes());
}

fn decode(buf: &[u8]) -> Option<(u64, u64)> {
    let seq = u64::from_le_bytes(buf.get(..8)?.try_into().ok()?);
    let t = u64::from_le_bytes(buf.get(8..16)?.try_into().ok()?);
    Some((seq, t))
}

/// A Zenoh session of a zenoh-alone path, configured as the bridges'
/// (`TELEPASS_BL_ZENOH_CONFIG` included).
fn zenoh_session(kind: PathKind, listen: bool) -> Result<zenoh::Session> {
    // Before Zenoh starts its threads: they inherit it, as the bridges' do.
    let nice: i32 = env(NICE_ENV)?.parse()?;
    // SAFETY: setpriority takes plain integers (this thread on Linux).
    if unsafe { libc::setpriority(libc::PRIO_PROCESS, 0, nice) } != 0 {
        bail!("nice {nice}: {}", std::io::Error::last_os_error());
    }
    let ep = bridge::Endpoint::parse(
        if listen { "--listen" } else { "--connect" },
        &format!("tcp/10.99.0.2:{}", kind.zenoh_port()),
    )?;
    let file = std::env::var_os("TELEPASS_BL_ZENOH_CONFIG").map(std::path::PathBuf::from);
    let (l, c) = if listen {
        (vec![ep], vec![])
    } else {
        (vec![], vec![ep])
    };
    let mut config = bridge::zconfig::build(file.as_deref(), &l, &c, None)?;
    if matches!(kind, PathKind::ZenohDefault | PathKind::ZenohExpress) {
        // Zenoh's own: a writer task per link, batching, priorities.
        for (k, v) in [
            ("transport/unicast/lowlatency", "false"),
            ("transport/unicast/qos/enabled", "true"),
        ] {
            config
                .insert_json5(k, v)
                .map_err(|e| anyhow!("zenoh config {k}: {e}"))?;
        }
    }
    zenoh::open(config)
        .wait()
        .map_err(|e| anyhow!("zenoh: {e}"))
}

/// A publisher with the per-sample options the bridges give a data hop.
fn zenoh_publisher(
    kind: PathKind,
    s: &zenoh::Session,
    key: &'static str,
) -> Result<zenoh::pubsub::Publisher<'static>> {
    let q = bridge::frame_qos(Hop::MasterToSlave.service());
    s.declare_publisher(key)
        .priority(q.priority)
        .congestion_control(q.congestion)
        .express(q.express || kind == PathKind::ZenohExpress)
        .wait()
        .map_err(|e| anyhow!("zenoh publisher: {e}"))
}

type ZenohSub =
    zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>>;

fn zenoh_subscriber(s: &zenoh::Session, key: &'static str) -> Result<ZenohSub> {
    s.declare_subscriber(key)
        .with(zenoh::handlers::FifoChannel::new(1024))
        .wait()
        .map_err(|e| anyhow!("zenoh subscriber: {e}"))
}

fn zenoh_recv(sub: &ZenohSub) -> Result<Option<(u64, u64)>> {
    let s = sub.try_recv().map_err(|e| anyhow!("zenoh recv: {e}"))?;
    Ok(s.and_then(|s| decode(&s.payload().to_bytes())))
}

// ------------------------------------------------------------------ echo

/// The two ends of a path: send a command (seq, stamp), receive the echoed
/// (cmd_seq, cmd_t_send_ns) of a reply.
trait Ping {
    fn send(&mut self, seq: u64, t_ns: u64) -> Result<()>;
    fn recv(&mut self) -> Result<Option<(u64, u64)>>;
    /// Tells the echo to exit: three times, in case one is lost.
    fn stop(&mut self) -> Result<()> {
        for _ in 0..3 {
            self.send(STOP, rt::now_ns())?;
        }
        Ok(())
    }
}

/// As the runtime publishes and receives (`runtime::iox`).
struct IoxPing {
    _node: iceoryx2::prelude::Node<iceoryx2::prelude::ipc::Service>,
    publ: IoxOutbox<CommandSample>,
    sub: IoxInbox<FeedbackSample>,
}

impl Ping for IoxPing {
    fn send(&mut self, seq: u64, t_ns: u64) -> Result<()> {
        let cmd = CommandSample {
            seq,
            t_send_ns: t_ns,
            x_m_rad: 0.1,
            ..CommandSample::default()
        };
        if !self.publ.publish(cmd) {
            bail!("command publish refused");
        }
        Ok(())
    }
    fn recv(&mut self) -> Result<Option<(u64, u64)>> {
        match self.sub.receive() {
            Ok(Some(s)) => Ok(Some((s.cmd_seq, s.cmd_t_send_ns))),
            Ok(None) => Ok(None),
            Err(e) => Err(anyhow!("receive: {e}")),
        }
    }
}

struct UdpPing(UdpSocket);

impl Ping for UdpPing {
    fn send(&mut self, seq: u64, t_ns: u64) -> Result<()> {
        let mut buf = [0u8; size_of::<CommandSample>()];
        encode(seq, t_ns, &mut buf);
        self.0.send(&buf).context("udp send")?;
        Ok(())
    }
    fn recv(&mut self) -> Result<Option<(u64, u64)>> {
        let mut buf = [0u8; size_of::<FeedbackSample>()];
        match self.0.recv(&mut buf) {
            Ok(n) => Ok(decode(&buf[..n])),
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => Ok(None),
            Err(e) => Err(e).context("udp recv"),
        }
    }
    /// The echo exits on the first STOP it reads and closes its port, so a
    /// later STOP draws an ICMP port-unreachable, which the next `send` on
    /// this connected socket reports as `ConnectionRefused`: that is the
    /// echo having gone, as asked, not a failure.
    fn stop(&mut self) -> Result<()> {
        let mut buf = [0u8; size_of::<CommandSample>()];
        encode(STOP, 0, &mut buf);
        for i in 0..3 {
            match self.0.send(&buf) {
                Ok(_) => {}
                Err(e) if i > 0 && e.kind() == std::io::ErrorKind::ConnectionRefused => break,
                Err(e) => return Err(e).context("udp send (stop)"),
            }
        }
        Ok(())
    }
}

struct ZenohPing {
    publ: zenoh::pubsub::Publisher<'static>,
    sub: ZenohSub,
    _session: zenoh::Session,
}

impl Ping for ZenohPing {
    fn send(&mut self, seq: u64, t_ns: u64) -> Result<()> {
        let mut buf = [0u8; size_of::<CommandSample>()];
        encode(seq, t_ns, &mut buf);
        self.publ
            .put(buf.to_vec())
            .wait()
            .map_err(|e| anyhow!("zenoh put: {e}"))
    }
    fn recv(&mut self) -> Result<Option<(u64, u64)>> {
        zenoh_recv(&self.sub)
    }
}

fn echo_main(kind: PathKind) -> Result<()> {
    tight_timer();
    let idle = |what: &str| anyhow!("echo ({what}): nothing for {CONNECT_TIMEOUT:?}");
    match kind {
        PathKind::Bridge | PathKind::Shm => {
            let ns = env(NS_ENV)?;
            let node = make_node(&ns, "bl_echo")?;
            let mut sub = runtime::iox::inbox::<CommandSample>(&node, &ns, Hop::MasterToSlave)?;
            let mut publ = runtime::iox::outbox::<FeedbackSample>(&node, &ns, Hop::SlaveToMaster)?;
            println!("ready");
            let mut own = 0;
            loop {
                let got = poll(CONNECT_TIMEOUT, || {
                    sub.receive().map_err(|e| anyhow!("receive: {e}"))
                })?
                .ok_or_else(|| idle(kind.name()))?;
                if got.seq == STOP {
                    return Ok(());
                }
                own += 1;
                let fb = FeedbackSample {
                    seq: own,
                    t_send_ns: rt::now_ns(),
                    cmd_seq: got.seq,
                    cmd_t_send_ns: got.t_send_ns,
                    ..FeedbackSample::default()
                };
                if !publ.publish(fb) {
                    bail!("feedback publish refused");
                }
            }
        }
        PathKind::Udp => {
            let sock = UdpSocket::bind(("0.0.0.0", UDP_PORT)).context("udp bind")?;
            sock.set_nonblocking(true)?;
            println!("ready");
            let mut buf = [0u8; size_of::<CommandSample>()];
            loop {
                let (n, from) = poll(CONNECT_TIMEOUT, || match sock.recv_from(&mut buf) {
                    Ok(v) => Ok(Some(v)),
                    Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => Ok(None),
                    Err(e) => Err(e).context("udp recv"),
                })?
                .ok_or_else(|| idle("udp"))?;
                let Some((seq, _)) = decode(&buf[..n]) else {
                    continue;
                };
                if seq == STOP {
                    return Ok(());
                }
                let mut out = [0u8; size_of::<FeedbackSample>()];
                out[..16].copy_from_slice(&buf[..16]);
                sock.send_to(&out, from).context("udp reply")?;
            }
        }
        PathKind::Zenoh | PathKind::ZenohDefault | PathKind::ZenohExpress => {
            let session = zenoh_session(kind, true)?;
            let sub = zenoh_subscriber(&session, PING_KEY)?;
            let publ = zenoh_publisher(kind, &session, PONG_KEY)?;
            println!("ready");
            loop {
                let (seq, t) =
                    poll(CONNECT_TIMEOUT, || zenoh_recv(&sub))?.ok_or_else(|| idle("zenoh"))?;
                if seq == STOP {
                    let _ = session.close().wait();
                    return Ok(());
                }
                let mut out = [0u8; size_of::<FeedbackSample>()];
                encode(seq, t, &mut out);
                publ.put(out.to_vec())
                    .wait()
                    .map_err(|e| anyhow!("zenoh put: {e}"))?;
            }
        }
    }
}

// ------------------------------------------------------------------ ping

fn open_ping(kind: PathKind) -> Result<Box<dyn Ping>> {
    Ok(match kind {
        PathKind::Bridge | PathKind::Shm => {
            let ns = env(NS_ENV)?;
            let node = make_node(&ns, "bl_ping")?;
            let publ = runtime::iox::outbox::<CommandSample>(&node, &ns, Hop::MasterToSlave)?;
            // The bridges run before the ping: its publishes must wake them.
            if (kind == PathKind::Bridge) != publ.wakes_bridge() {
                bail!(
                    "{}: the command publisher {} a bridge",
                    kind.name(),
                    if publ.wakes_bridge() {
                        "wakes"
                    } else {
                        "does not wake"
                    }
                );
            }
            let sub = runtime::iox::inbox::<FeedbackSample>(&node, &ns, Hop::SlaveToMaster)?;
            Box::new(IoxPing {
                _node: node,
                publ,
                sub,
            })
        }
        PathKind::Udp => {
            let sock = UdpSocket::bind(("0.0.0.0", 0)).context("udp bind")?;
            sock.connect((env(ADDR_ENV)?.as_str(), UDP_PORT))
                .context("udp connect")?;
            sock.set_nonblocking(true)?;
            Box::new(UdpPing(sock))
        }
        PathKind::Zenoh | PathKind::ZenohDefault | PathKind::ZenohExpress => {
            let session = zenoh_session(kind, false)?;
            Box::new(ZenohPing {
                publ: zenoh_publisher(kind, &session, PING_KEY)?,
                sub: zenoh_subscriber(&session, PONG_KEY)?,
                _session: session,
            })
        }
    })
}

/// Sends until the path answers (the bridges discovered the services), a
/// warm-up, then `rounds` measured round trips, one `r RTT PUBLISH` line
/// each (ns; PUBLISH: the CPU time of the send call), on stdout. At a rate
/// (`TELEPASS_BL_RATE_HZ`) it sends on that grid whatever comes back,
/// says `measuring` and `measured` around the measured part, and `lost N`.
fn ping_main(kind: PathKind) -> Result<()> {
    tight_timer();
    let rounds: usize = env(ROUNDS_ENV)?.parse()?;
    let rate: Option<u64> = std::env::var(RATE_ENV)
        .ok()
        .map(|r| r.parse())
        .transpose()?;
    let mut p = open_ping(kind)?;
    let mut seq = 0u64;
    // Connect: one command every 10 ms until one comes back.
    let began = Instant::now();
    loop {
        seq += 1;
        p.send(seq, rt::now_ns())?;
        let want = seq;
        let back = poll(Duration::from_millis(10), || {
            Ok(p.recv()?.filter(|&(s, _)| s == want))
        })?;
        if back.is_some() {
            break;
        }
        if began.elapsed() > CONNECT_TIMEOUT {
            bail!("{}: no answer within {CONNECT_TIMEOUT:?}", kind.name());
        }
    }
    let warmup = (rounds / 10).max(50);
    let out = match rate {
        Some(hz) => at_rate(p.as_mut(), &mut seq, warmup, rounds, hz)?,
        None => ping_pong(p.as_mut(), kind, &mut seq, warmup, rounds)?,
    };
    p.stop()?;
    print!("{out}");
    println!("done");
    Ok(())
}

fn ping_pong(
    p: &mut dyn Ping,
    kind: PathKind,
    seq: &mut u64,
    warmup: usize,
    rounds: usize,
) -> Result<String> {
    let mut out = String::new();
    for i in 0..warmup + rounds {
        *seq += 1;
        let cpu0 = thread_cpu_ns();
        let t_tx = rt::now_ns();
        p.send(*seq, t_tx)?;
        let cpu = thread_cpu_ns() - cpu0;
        let want = *seq;
        let (_, stamp) = poll(REPLY_TIMEOUT, || Ok(p.recv()?.filter(|&(s, _)| s == want)))?
            .ok_or_else(|| anyhow!("{}: reply {want} lost", kind.name()))?;
        // The round trip on the ping's clock, from the echoed send stamp.
        let rtt = rt::now_ns().saturating_sub(stamp);
        if i >= warmup {
            out.push_str(&format!("r {rtt} {cpu}\n"));
        }
    }
    Ok(out)
}

/// Takes the replies to seq `first` and later until `until_ns`, each as an
/// `r RTT 0` line in `out`; how many.
fn replies_until(p: &mut dyn Ping, first: u64, until_ns: u64, out: &mut String) -> Result<usize> {
    let mut got = 0;
    while rt::now_ns() < until_ns {
        match p.recv()? {
            Some((s, stamp)) if s >= first => {
                got += 1;
                out.push_str(&format!("r {} 0\n", rt::now_ns().saturating_sub(stamp)));
            }
            Some(_) => {}
            None => std::thread::sleep(POLL_SLEEP),
        }
    }
    Ok(got)
}

fn at_rate(
    p: &mut dyn Ping,
    seq: &mut u64,
    warmup: usize,
    rounds: usize,
    hz: u64,
) -> Result<String> {
    use std::io::Write as _;
    let period = 1_000_000_000 / hz.max(1);
    let mut out = String::new();
    let first = *seq + 1 + warmup as u64;
    let (mut got, mut next) = (0usize, rt::now_ns());
    let total = warmup + rounds;
    for i in 0..=total {
        // Whatever came back before the next send is due.
        got += replies_until(p, first, next, &mut out)?;
        if i == warmup {
            println!("measuring");
            std::io::stdout().flush()?;
        }
        if i == total {
            break;
        }
        *seq += 1;
        p.send(*seq, rt::now_ns())?;
        next += period;
    }
    // The last replies in flight.
    got += replies_until(p, first, rt::now_ns() + 100_000_000, &mut out)?;
    println!("measured");
    out.push_str(&format!("lost {}\n", rounds.saturating_sub(got)));
    Ok(out)
}

// ---------------------------------------------------------------- driver

/// Starts this bench binary on `host` as `role` of `kind`.
fn spawn(
    host: &Host,
    role: &str,
    kind: PathKind,
    ns: &str,
    rounds: usize,
    rate: Option<u64>,
    log: &Path,
) -> Result<Child> {
    let exe = std::env::current_exe()?;
    let err = std::fs::File::create(log)?;
    let mut c = host.command(&exe.display().to_string(), &[]);
    c.env(ROLE_ENV, role)
        .env(PATH_ENV, kind.name())
        .env(NS_ENV, ns)
        .env(ROUNDS_ENV, rounds.to_string())
        .env(ADDR_ENV, "10.99.0.2")
        .env(
            NICE_ENV,
            BRIDGE_NICE
                .load(std::sync::atomic::Ordering::Relaxed)
                .to_string(),
        )
        .stdout(Stdio::piped())
        .stderr(err);
    if let Some(hz) = rate {
        c.env(RATE_ENV, hz.to_string());
    }
    c.spawn()
        .with_context(|| format!("spawn {role} on host {}", host.label))
}

/// What one block measured.
#[derive(Default)]
struct Block {
    rtt: Vec<u64>,
    publish: Vec<u64>,
    lost: u64,
    /// CPU seconds of each bridge over the measured part (rate blocks).
    cpu: Option<[f64; 2]>,
    secs: f64,
}

/// One block of `rounds` round trips on `kind`; at `rate`, with the CPU
/// time of the processes `bridges` over its measured part.
fn block(
    h: &Hosts,
    kind: PathKind,
    ns: &str,
    rounds: usize,
    rate: Option<u64>,
    bridges: [u32; 2],
    dir: &Path,
) -> Result<Block> {
    let echo_host = if kind == PathKind::Shm { &h.a } else { &h.b };
    let tag = if rate.is_some() { "rate" } else { kind.name() };
    let elog = dir.join(format!("echo-{tag}.log"));
    let mut echo = spawn(echo_host, "echo", kind, ns, rounds, rate, &elog)?;
    let out = echo.stdout.take().context("echo stdout")?;
    let mut first = String::new();
    BufReader::new(out).read_line(&mut first)?;
    if first.trim() != "ready" {
        let _ = echo.kill();
        let _ = echo.wait();
        bail!(
            "{} echo did not start: {}",
            kind.name(),
            std::fs::read_to_string(&elog)?
        );
    }
    let plog = dir.join(format!("ping-{tag}.log"));
    let mut ping = spawn(&h.a, "ping", kind, ns, rounds, rate, &plog)?;
    let stdout = ping.stdout.take().context("ping stdout")?;
    let mut b = Block::default();
    let cpu = || bridges.map(|p| bench::cpu_seconds(p).unwrap_or(f64::NAN));
    let (mut t0, mut c0) = (Instant::now(), cpu());
    let mut done = false;
    for line in BufReader::new(stdout).lines() {
        let line = line?;
        let mut w = line.split_whitespace();
        match w.next() {
            Some("measuring") => (t0, c0) = (Instant::now(), cpu()),
            Some("measured") => {
                let c1 = cpu();
                b.secs = t0.elapsed().as_secs_f64();
                b.cpu = Some([c1[0] - c0[0], c1[1] - c0[1]]);
            }
            Some("r") => {
                let num = |s: Option<&str>| -> Result<u64> {
                    s.context("short line")?.parse().context("ping line")
                };
                b.rtt.push(num(w.next())?);
                b.publish.push(num(w.next())?);
            }
            Some("lost") => b.lost = w.next().context("lost")?.parse()?,
            Some("done") => done = true,
            _ => {}
        }
    }
    let res = ping.wait()?;
    let echo_ok = echo.wait()?;
    if !res.success() || !echo_ok.success() || !done {
        bail!(
            "{}: ping {} / echo {}{}: {} {}",
            kind.name(),
            res,
            echo_ok,
            if done { "" } else { " (output cut short)" },
            std::fs::read_to_string(&plog)?.trim(),
            std::fs::read_to_string(&elog)?.trim()
        );
    }
    Ok(b)
}

struct Row {
    kind: PathKind,
    p: rt::Percentiles,
}

/// Each bridge's CPU per second while nothing crosses but heartbeats.
fn idle_cpu(bridges: [u32; 2], secs: u64) -> [f64; 2] {
    let c0 = bridges.map(|p| bench::cpu_seconds(p).unwrap_or(f64::NAN));
    std::thread::sleep(Duration::from_secs(secs));
    let c1 = bridges.map(|p| bench::cpu_seconds(p).unwrap_or(f64::NAN));
    [(c1[0] - c0[0]) / secs as f64, (c1[1] - c0[1]) / secs as f64]
}

fn driver(quick: bool) -> Result<()> {
    // SAFETY: geteuid has no preconditions.
    if unsafe { libc::geteuid() } != 0 || !bench::has_cmd("ip") {
        println!(
            "bridge_latency: skipped: needs root and ip(8) for the emulated hosts \
             (network namespaces, a veth pair, private mounts)"
        );
        return Ok(());
    }
    let scale = if quick { 5 } else { 1 };
    let rounds = ROUNDS / scale;
    let scratch = tempfile::Builder::new().prefix("telepass-bl-").tempdir()?;
    let dir = scratch.path();
    let h = Hosts::new("blat");
    let config = hosts::bridged_config(dir, 10.0, "shim = \"none\"", "");
    if let Ok(e) = config::Experiment::load(&config) {
        BRIDGE_NICE.store(e.bridge.nice, std::sync::atomic::Ordering::Relaxed);
    }
    let ns = format!("tpbl{}", std::process::id());
    let ns_shm = format!("tpbls{}", std::process::id());
    let cfg = config.display().to_string();
    // TELEPASS_BL_ZENOH_CONFIG=FILE: both bridges start from this Zenoh config.
    let zenoh = std::env::var("TELEPASS_BL_ZENOH_CONFIG").ok();
    let extra: Vec<String> = zenoh
        .map(|z| vec!["--zenoh-config".to_string(), z])
        .unwrap_or_default();
    let mut br = Bridges::start(&h, &ns, &cfg, &extra, dir, CONNECT_TIMEOUT);
    let bridges = [br.a.id(), br.b.id()];
    for pid in bridges {
        let comm = bench::read_trim(&format!("/proc/{pid}/comm"));
        if comm != "telepass" {
            bail!("pid {pid} is {comm:?}, not the bridge: its CPU time would be another's");
        }
    }
    println!(
        "bridge_latency: {rounds} round trips per path in {PASSES} alternated blocks (+10 % warm-up \
         each); host A 10.99.0.1, host B 10.99.0.2 (veth); bridge poll (publishers that do not \
         wake it) from {} µs",
        toml_poll_us(&config)
    );
    // Settled: the first discoveries are over.
    std::thread::sleep(Duration::from_secs(2));
    let idle = idle_cpu(bridges, IDLE_S / scale as u64 + 1);

    let mut hist: Vec<(PathKind, LatencyHistogram, LatencyHistogram)> = Vec::new();
    for k in PathKind::ALL {
        hist.push((
            k,
            LatencyHistogram::new(k.name(), HIST_MAX_NS)?,
            LatencyHistogram::new(k.name(), HIST_MAX_NS)?,
        ));
    }
    let mut failed = Vec::new();
    let mut worst: Vec<(PathKind, f64, f64, f64)> = Vec::new();
    for _ in 0..PASSES {
        for (k, hgram, pubs) in hist.iter_mut() {
            if failed.contains(&k.name()) {
                continue;
            }
            let ns_k = if *k == PathKind::Shm { &ns_shm } else { &ns };
            match block(&h, *k, ns_k, rounds / PASSES, None, bridges, dir) {
                Ok(b) => {
                    let mut one = LatencyHistogram::new(k.name(), HIST_MAX_NS)?;
                    for &x in &b.rtt {
                        hgram.record(x);
                        one.record(x);
                    }
                    b.publish.iter().for_each(|&x| pubs.record(x));
                    let s = one.summary_us();
                    worst.push((*k, s.p50, s.p99, s.p999));
                }
                Err(e) => {
                    eprintln!("{}: FAILED: {e:#}", k.name());
                    failed.push(k.name());
                }
            }
        }
    }
    // 1 kHz both ways through the bridges.
    let rate_rounds = (RATE_HZ * RATE_S) as usize / scale;
    let drops_before = hosts::reported_drops(dir);
    let rate = block(
        &h,
        PathKind::Bridge,
        &ns,
        rate_rounds,
        Some(RATE_HZ),
        bridges,
        dir,
    );
    // The bridges report drops once a second: wait for the last report.
    std::thread::sleep(Duration::from_millis(1100));
    let rate_drops = hosts::reported_drops(dir) - drops_before;
    br.interrupt();
    drop(h);

    let rows: Vec<Row> = hist
        .iter()
        .filter(|(k, _, _)| !failed.contains(&k.name()))
        .map(|(k, hg, _)| Row {
            kind: *k,
            p: hg.summary_us(),
        })
        .collect();
    println!();
    println!(
        "| path | p50 µs | p99 µs | p99.9 µs | max µs | round trips | worst block p50 / p99 / p99.9 µs |\n|---|---:|---:|---:|---:|---:|---:|"
    );
    let worst_of = |k: PathKind| {
        worst
            .iter()
            .filter(|w| w.0 == k)
            .fold((0.0f64, 0.0f64, 0.0f64), |a, w| {
                (a.0.max(w.1), a.1.max(w.2), a.2.max(w.3))
            })
    };
    for r in &rows {
        let w = worst_of(r.kind);
        println!(
            "| {} | {:.1} | {:.1} | {:.1} | {:.1} | {} | {:.1} / {:.1} / {:.1} |",
            r.kind.label(),
            r.p.p50,
            r.p.p99,
            r.p.p999,
            r.p.max,
            r.p.count,
            w.0,
            w.1,
            w.2
        );
    }
    let get = |k: PathKind| rows.iter().find(|r| r.kind == k).map(|r| r.p);
    let mut verdict = serde_json::Value::Null;
    if let (Some(b), Some(u)) = (get(PathKind::Bridge), get(PathKind::Udp)) {
        let t = [
            ("p50", b.p50, 2.0 * u.p50),
            ("p99", b.p99, 2.0 * u.p99),
            ("p99.9", b.p999, 2000.0),
        ];
        println!();
        for (what, got, limit) in t {
            println!(
                "target bridge {what} {got:.1} µs ≤ {limit:.1} µs: {}",
                if got <= limit { "met" } else { "NOT met" }
            );
        }
        verdict = serde_json::json!(t
            .iter()
            .map(|(w, g, l)| serde_json::json!({ "what": w, "us": g, "limit_us": l, "met": g <= l }))
            .collect::<Vec<_>>());
        println!(
            "bridge vs UDP on the same veth: p50 {:+.1} µs (ratio {:.1}×)",
            b.p50 - u.p50,
            b.p50 / u.p50.max(f64::MIN_POSITIVE)
        );
    }
    if let (Some(b), Some(z)) = (get(PathKind::Bridge), get(PathKind::Zenoh)) {
        println!(
            "bridge vs Zenoh alone: p50 {:+.1} µs, p99 {:+.1} µs, p99.9 {:+.1} µs (p50 ratio {:.2}×)",
            b.p50 - z.p50,
            b.p99 - z.p99,
            b.p999 - z.p999,
            b.p50 / z.p50.max(f64::MIN_POSITIVE)
        );
    }
    if let (Some(b), Some(s)) = (get(PathKind::Bridge), get(PathKind::Shm)) {
        println!(
            "bridge added latency over shared memory: p50 {:+.1} µs (ratio {:.1}×)",
            b.p50 - s.p50,
            b.p50 / s.p50.max(f64::MIN_POSITIVE)
        );
    }
    let pub_of = |k: PathKind| {
        hist.iter()
            .find(|(x, _, _)| *x == k)
            .map(|(_, _, p)| p.summary_us())
    };
    let (pb, ps) = (pub_of(PathKind::Bridge), pub_of(PathKind::Shm));
    if let (Some(pb), Some(ps)) = (pb, ps) {
        println!(
            "publish call (its thread's CPU time) on a crossing hop, with the bridge's wake: p50 \
             {:.2} µs, p99 {:.2} µs; on the same hop without a bridge: p50 {:.2} µs, p99 {:.2} µs \
             (the notification: {:+.2} µs p50)",
            pb.p50,
            pb.p99,
            ps.p50,
            ps.p99,
            pb.p50 - ps.p50
        );
    }
    println!(
        "bridge CPU idle: A {:.1} ms/s, B {:.1} ms/s",
        idle[0] * 1e3,
        idle[1] * 1e3
    );
    let mut rate_json = serde_json::Value::Null;
    match &rate {
        Ok(r) => {
            let cpu = r.cpu.unwrap_or([f64::NAN; 2]).map(|c| c / r.secs.max(1e-9));
            let mut hg = LatencyHistogram::new("rate", HIST_MAX_NS)?;
            r.rtt.iter().for_each(|&x| hg.record(x));
            let s = hg.summary_us();
            println!(
                "bridge CPU at {RATE_HZ} Hz both ways: A {:.1} ms/s, B {:.1} ms/s; {} of {rate_rounds} \
                 replies lost, {rate_drops} frame(s) the bridges reported dropped; round trip p50 \
                 {:.1} µs, p99 {:.1} µs, p99.9 {:.1} µs",
                cpu[0] * 1e3,
                cpu[1] * 1e3,
                r.lost,
                s.p50,
                s.p99,
                s.p999
            );
            rate_json = serde_json::json!({
                "hz": RATE_HZ, "rounds": rate_rounds, "lost": r.lost, "reported_drops": rate_drops,
                "cpu_ms_per_s": { "a": cpu[0] * 1e3, "b": cpu[1] * 1e3 },
                "round_trip": bench::pcts_json(&s),
            });
        }
        Err(e) => {
            eprintln!("rate: FAILED: {e:#}");
            failed.push("rate");
        }
    }
    let json = serde_json::json!({
        "bench": "bridge_latency",
        "quick": quick,
        "paths": rows.iter().map(|r| {
            let w = worst_of(r.kind);
            serde_json::json!({
                "path": r.kind.name(), "p50_us": r.p.p50, "p99_us": r.p.p99, "p999_us": r.p.p999,
                "max_us": r.p.max, "count": r.p.count,
                "worst_block": { "p50_us": w.0, "p99_us": w.1, "p999_us": w.2 },
            })
        }).collect::<Vec<_>>(),
        "targets": verdict,
        "publish_us": {
            "with_wake": pb.as_ref().map(bench::pcts_json),
            "without_bridge": ps.as_ref().map(bench::pcts_json),
        },
        "cpu_idle_ms_per_s": { "a": idle[0] * 1e3, "b": idle[1] * 1e3 },
        "rate": rate_json,
        "failed": failed,
        "machine": bench::machine(serde_json::json!({})),
        "date": bench::utc_now(),
    });
    // The bridges' own lines (stderr), kept beside the figures.
    for host in ["a", "b"] {
        let from = dir.join(format!("bridge-{host}.log"));
        let to = bench::out_dir()?.join(format!("bridge_latency_bridge-{host}.log"));
        let _ = std::fs::copy(from, to);
    }
    let out = bench::out_dir()?.join("bridge_latency.json");
    std::fs::write(&out, serde_json::to_string_pretty(&json)?)?;
    println!("wrote {}", out.display());
    if !failed.is_empty() {
        bail!("paths failed: {}", failed.join(", "));
    }
    Ok(())
}

/// `[bridge] poll_us` as the bridges run it.
/// `[bridge] nice` of the bench's config, for Zenoh alone (set by the driver).
static BRIDGE_NICE: std::sync::atomic::AtomicI32 = std::sync::atomic::AtomicI32::new(-10);

fn toml_poll_us(config: &Path) -> String {
    config::Experiment::load(config)
        .map(|e| e.bridge.poll_us.to_string())
        .unwrap_or_else(|_| "?".into())
}

fn main() {
    let r = match (std::env::var(ROLE_ENV), std::env::var(PATH_ENV)) {
        (Ok(role), Ok(path)) => match (role.as_str(), PathKind::from_name(&path)) {
            ("echo", Some(k)) => echo_main(k),
            ("ping", Some(k)) => ping_main(k),
            _ => Err(anyhow!("unknown role {role:?} or path {path:?}")),
        },
        _ => driver(std::env::args().any(|a| a == "--quick")),
    };
    if let Err(e) = r {
        eprintln!("bridge_latency: {e:#}");
        std::process::exit(1);
    }
}
