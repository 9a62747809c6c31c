//! Round trip master → slave → master across two emulated hosts (network
//! namespaces with their own /dev/shm and iceoryx2 root, joined by a veth
//! pair: `tests/hosts`), three ways, in alternated blocks:
//! - `bridge`: telepass's command and feedback services (`CommandSample` on
//!   `command/master_to_slave`, `FeedbackSample` v2 back on
//!   `feedback/slave_to_master`) between host A and host B, carried by one
//!   `telepass bridge` on each host over TCP on the veth;
//! - `shm`: the same services and samples, ping and echo both on host A
//!   (shared memory only, no bridge);
//! - `udp`: a datagram of each sample's size on the same veth.
//!
//! The ping (the "master", host A) sends a command stamped on its clock;
//! the echo (the "slave") answers at once with a feedback sample that
//! echoes the command's `seq` and send stamp (`cmd_seq`, `cmd_t_send_ns`),
//! so the round trip is measured on the ping's clock alone, as the master
//! measures it. Both sides poll the same way on every path: try to
//! receive, else sleep 20 µs (timer slack 1 ns); SCHED_OTHER, not pinned
//! (a 2-core machine also runs the bridges and Zenoh's threads).
//!
//! Prints p50, p99, p99.9 and max per path and the bridge's added latency
//! (bridge p50 − shm p50, and their ratio); writes
//! `target/telepass-bench/bridge_latency.json`. Needs root (namespaces,
//! veth, mounts); without it, says so and exits.
//!
//! `cargo bench --bench bridge_latency` (`-- --quick`: 5× fewer rounds).

// The emulated hosts of the bridge tests, reused (it allows its own dead code).
#[path = "../tests/hosts/mod.rs"]
mod hosts;

mod common;

use std::io::{BufRead, BufReader};
use std::net::UdpSocket;
use std::path::Path;
use std::process::{Child, Stdio};
use std::time::Duration;

use anyhow::{Context, Result, anyhow, bail};
use hosts::{Host, Hosts, Lines};
use protocol::{CommandSample, FeedbackSample, Hop, ServiceQos, make_node};
use rt::LatencyHistogram;

const ROLE_ENV: &str = "TELEPASS_BL_ROLE";
const PATH_ENV: &str = "TELEPASS_BL_PATH";
const NS_ENV: &str = "TELEPASS_BL_NS";
const ROUNDS_ENV: &str = "TELEPASS_BL_ROUNDS";
const ADDR_ENV: &str = "TELEPASS_BL_ADDR";
/// UDP port of the echo.
const UDP_PORT: u16 = 7450;
/// The ping's last command: the echo stops.
const STOP: u64 = u64::MAX;
/// Blocks per path, alternated.
const PASSES: usize = 3;
const ROUNDS: usize = 6_000;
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
}

impl PathKind {
    const ALL: [PathKind; 3] = [PathKind::Bridge, PathKind::Shm, PathKind::Udp];

    fn name(self) -> &'static str {
        match self {
            PathKind::Bridge => "bridge",
            PathKind::Shm => "shm",
            PathKind::Udp => "udp",
        }
    }

    fn label(self) -> &'static str {
        match self {
            PathKind::Bridge => "bridge (Zenoh/TCP, veth)",
            PathKind::Shm => "shared memory (one host)",
            PathKind::Udp => "UDP (veth)",
        }
    }

    fn from_name(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|k| k.name() == s)
    }
}

fn env(key: &str) -> Result<String> {
    std::env::var(key).with_context(|| format!("{key} not set"))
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

struct IoxPing {
    _node: iceoryx2::prelude::Node<iceoryx2::prelude::ipc::Service>,
    publ: iceoryx2::port::publisher::Publisher<iceoryx2::prelude::ipc::Service, CommandSample, ()>,
    sub:
        iceoryx2::port::subscriber::Subscriber<iceoryx2::prelude::ipc::Service, FeedbackSample, ()>,
}

impl Ping for IoxPing {
    fn send(&mut self, seq: u64, t_ns: u64) -> Result<()> {
        let cmd = CommandSample {
            seq,
            t_send_ns: t_ns,
            x_m_rad: 0.1,
            ..CommandSample::default()
        };
        if !protocol::publish(&self.publ, cmd) {
            bail!("command publish refused");
        }
        Ok(())
    }
    fn recv(&mut self) -> Result<Option<(u64, u64)>> {
        match self.sub.receive() {
            Ok(Some(s)) => Ok(Some((s.payload().cmd_seq, s.payload().cmd_t_send_ns))),
            Ok(None) => Ok(None),
            Err(e) => Err(anyhow!("receive: {e:?}")),
        }
    }
}

struct UdpPing(UdpSocket);

impl Ping for UdpPing {
    fn send(&mut self, seq: u64, t_ns: u64) -> Result<()> {
        let mut buf = [0u8; size_of::<CommandSample>()];
        buf[..8].copy_from_slice(&seq.to_le_bytes());
        buf[8..16].copy_from_slice(&t_ns.to_le_bytes());
        self.0.send(&buf).context("udp send")?;
        Ok(())
    }
    fn recv(&mut self) -> Result<Option<(u64, u64)>> {
        let mut buf = [0u8; size_of::<FeedbackSample>()];
        match self.0.recv(&mut buf) {
            Ok(n) if n >= 16 => Ok(Some((
                u64::from_le_bytes(buf[..8].try_into()?),
                u64::from_le_bytes(buf[8..16].try_into()?),
            ))),
            Ok(_) => Ok(None),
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
        buf[..8].copy_from_slice(&STOP.to_le_bytes());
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

fn echo_main(kind: PathKind) -> Result<()> {
    tight_timer();
    let idle = |what: &str| anyhow!("echo ({what}): nothing for {CONNECT_TIMEOUT:?}");
    match kind {
        PathKind::Bridge | PathKind::Shm => {
            let ns = env(NS_ENV)?;
            let node = make_node(&ns, "bl_echo")?;
            let sub = protocol::open_subscriber::<CommandSample>(
                &node,
                &ns,
                Hop::MasterToSlave.service(),
                &ServiceQos::DATA,
            )?;
            let publ = protocol::open_publisher::<FeedbackSample>(
                &node,
                &ns,
                Hop::SlaveToMaster.service(),
                &ServiceQos::DATA,
            )?;
            println!("ready");
            let mut own = 0;
            loop {
                let got = poll(CONNECT_TIMEOUT, || match sub.receive() {
                    Ok(Some(s)) => Ok(Some(*s.payload())),
                    Ok(None) => Ok(None),
                    Err(e) => Err(anyhow!("receive: {e:?}")),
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
                if !protocol::publish(&publ, fb) {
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
                if n < 16 {
                    continue;
                }
                if u64::from_le_bytes(buf[..8].try_into()?) == STOP {
                    return Ok(());
                }
                let mut out = [0u8; size_of::<FeedbackSample>()];
                out[..16].copy_from_slice(&buf[..16]);
                sock.send_to(&out, from).context("udp reply")?;
            }
        }
    }
}

// ------------------------------------------------------------------ ping

/// Sends until the path answers (the bridges discovered the services), a
/// warm-up, then `rounds` measured round trips, one per line on stdout.
fn ping_main(kind: PathKind) -> Result<()> {
    tight_timer();
    let rounds: usize = env(ROUNDS_ENV)?.parse()?;
    let mut p: Box<dyn Ping> = match kind {
        PathKind::Bridge | PathKind::Shm => {
            let ns = env(NS_ENV)?;
            let node = make_node(&ns, "bl_ping")?;
            let publ = protocol::open_publisher::<CommandSample>(
                &node,
                &ns,
                Hop::MasterToSlave.service(),
                &ServiceQos::DATA,
            )?;
            let sub = protocol::open_subscriber::<FeedbackSample>(
                &node,
                &ns,
                Hop::SlaveToMaster.service(),
                &ServiceQos::DATA,
            )?;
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
    };
    let mut seq = 0u64;
    // Connect: one command every 10 ms until one comes back.
    let began = std::time::Instant::now();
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
    let mut out = String::new();
    for i in 0..warmup + rounds {
        seq += 1;
        let t_tx = rt::now_ns();
        p.send(seq, t_tx)?;
        let want = seq;
        let (_, stamp) = poll(REPLY_TIMEOUT, || Ok(p.recv()?.filter(|&(s, _)| s == want)))?
            .ok_or_else(|| anyhow!("{}: reply {seq} lost", kind.name()))?;
        // The round trip on the ping's clock, from the echoed send stamp.
        let rtt = rt::now_ns().saturating_sub(stamp);
        if i >= warmup {
            out.push_str(&format!("{rtt}\n"));
        }
    }
    p.stop()?;
    print!("{out}");
    println!("done");
    Ok(())
}

// ---------------------------------------------------------------- driver

/// Starts this bench binary on `host` as `role` of `kind`.
fn spawn(
    host: &Host,
    role: &str,
    kind: PathKind,
    ns: &str,
    rounds: usize,
    log: &Path,
) -> Result<Child> {
    let exe = std::env::current_exe()?;
    let err = std::fs::File::create(log)?;
    host.command(&exe.display().to_string(), &[])
        .env(ROLE_ENV, role)
        .env(PATH_ENV, kind.name())
        .env(NS_ENV, ns)
        .env(ROUNDS_ENV, rounds.to_string())
        .env(ADDR_ENV, "10.99.0.2")
        .stdout(Stdio::piped())
        .stderr(err)
        .spawn()
        .with_context(|| format!("spawn {role} on host {}", host.label))
}

/// One block of `rounds` round trips on `kind`.
fn block(h: &Hosts, kind: PathKind, ns: &str, rounds: usize, dir: &Path) -> Result<Vec<u64>> {
    let echo_host = if kind == PathKind::Shm { &h.a } else { &h.b };
    let elog = dir.join(format!("echo-{}.log", kind.name()));
    let mut echo = spawn(echo_host, "echo", kind, ns, rounds, &elog)?;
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
    let plog = dir.join(format!("ping-{}.log", kind.name()));
    let ping = spawn(&h.a, "ping", kind, ns, rounds, &plog)?;
    let res = ping.wait_with_output()?;
    let echo_ok = echo.wait()?;
    if !res.status.success() || !echo_ok.success() {
        bail!(
            "{}: ping {} / echo {}: {} {}",
            kind.name(),
            res.status,
            echo_ok,
            std::fs::read_to_string(&plog)?.trim(),
            std::fs::read_to_string(&elog)?.trim()
        );
    }
    let text = String::from_utf8_lossy(&res.stdout);
    if !text.trim_end().ends_with("done") {
        bail!("{}: ping output cut short", kind.name());
    }
    text.lines()
        .filter(|l| *l != "done")
        .map(|l| l.parse::<u64>().context("ping line"))
        .collect()
}

struct Row {
    kind: PathKind,
    p50: f64,
    p99: f64,
    p999: f64,
    max: f64,
    count: u64,
}

fn driver(quick: bool) -> Result<()> {
    // SAFETY: geteuid has no preconditions.
    if unsafe { libc::geteuid() } != 0 || !common::has_cmd("ip") {
        println!(
            "bridge_latency: skipped: needs root and ip(8) for the emulated hosts \
             (network namespaces, a veth pair, private mounts)"
        );
        return Ok(());
    }
    let rounds = if quick { ROUNDS / 5 } else { ROUNDS };
    let scratch = tempfile::Builder::new().prefix("telepass-bl-").tempdir()?;
    let dir = scratch.path();
    let h = Hosts::new("blat");
    let config = hosts::bridged_config(dir, 10.0, "shim = \"none\"", "");
    let ns = format!("tpbl{}", std::process::id());
    let ns_shm = format!("tpbls{}", std::process::id());
    let cfg = config.display().to_string();
    // TELEPASS_BL_ZENOH_CONFIG=FILE: both bridges start from this Zenoh config.
    let zenoh = std::env::var("TELEPASS_BL_ZENOH_CONFIG").ok();
    let args = |flag: &'static str| -> Vec<String> {
        let mut v = hosts::bridge_args(&ns, &cfg, flag, &h.b);
        if let Some(z) = &zenoh {
            v.extend(["--zenoh-config".to_string(), z.clone()]);
        }
        v
    };
    let b_args = args("--listen");
    let a_args = args("--connect");
    let b_refs: Vec<&str> = b_args.iter().map(String::as_str).collect();
    let a_refs: Vec<&str> = a_args.iter().map(String::as_str).collect();
    let (mut bb, _lb): (Child, Lines) =
        hosts::start_bridge(&h.b, &b_refs, &dir.join("bridge-b.log"));
    let (mut ba, mut la) = hosts::start_bridge(&h.a, &a_refs, &dir.join("bridge-a.log"));
    la.wait_for("A's peer", CONNECT_TIMEOUT, |l| {
        l.contains("bridge: peer") && l.contains("connected")
    });
    println!(
        "bridge_latency: {rounds} round trips per path in {PASSES} alternated blocks (+10 % warm-up \
         each); host A 10.99.0.1, host B 10.99.0.2 (veth); bridge poll {} µs",
        toml_poll_us(&config)
    );

    let mut hist: Vec<(PathKind, LatencyHistogram)> = Vec::new();
    for k in PathKind::ALL {
        hist.push((k, LatencyHistogram::new(k.name(), HIST_MAX_NS)?));
    }
    let mut failed = Vec::new();
    for _ in 0..PASSES {
        for (k, hgram) in hist.iter_mut() {
            if failed.contains(&k.name()) {
                continue;
            }
            let ns_k = if *k == PathKind::Shm { &ns_shm } else { &ns };
            match block(&h, *k, ns_k, rounds / PASSES, dir) {
                Ok(v) => v.into_iter().for_each(|x| hgram.record(x)),
                Err(e) => {
                    eprintln!("{}: FAILED: {e:#}", k.name());
                    failed.push(k.name());
                }
            }
        }
    }
    hosts::interrupt(&mut ba, "bridge A");
    hosts::interrupt(&mut bb, "bridge B");
    drop(h);

    let rows: Vec<Row> = hist
        .iter()
        .filter(|(k, _)| !failed.contains(&k.name()))
        .map(|(k, hg)| {
            let s = hg.summary_us();
            Row {
                kind: *k,
                p50: s.p50,
                p99: s.p99,
                p999: s.p999,
                max: s.max,
                count: s.count,
            }
        })
        .collect();
    println!();
    println!(
        "| path | p50 µs | p99 µs | p99.9 µs | max µs | round trips |\n|---|---:|---:|---:|---:|---:|"
    );
    for r in &rows {
        println!(
            "| {} | {:.1} | {:.1} | {:.1} | {:.1} | {} |",
            r.kind.label(),
            r.p50,
            r.p99,
            r.p999,
            r.max,
            r.count
        );
    }
    let get = |k: PathKind| rows.iter().find(|r| r.kind == k);
    let mut added = serde_json::Value::Null;
    if let (Some(b), Some(s)) = (get(PathKind::Bridge), get(PathKind::Shm)) {
        let ratio = if s.p50 > 0.0 { b.p50 / s.p50 } else { f64::NAN };
        println!(
            "\nbridge added latency (round trip, both bridges): p50 {:+.1} µs over shared memory \
             (bridge/shm p50 ratio {ratio:.1}×)",
            b.p50 - s.p50
        );
        added = serde_json::json!({ "p50_us": b.p50 - s.p50, "ratio_p50": ratio });
        if let Some(u) = get(PathKind::Udp) {
            println!(
                "bridge vs UDP on the same veth: p50 {:+.1} µs (ratio {:.1}×)",
                b.p50 - u.p50,
                if u.p50 > 0.0 { b.p50 / u.p50 } else { f64::NAN }
            );
        }
    }
    let json = serde_json::json!({
        "bench": "bridge_latency",
        "quick": quick,
        "paths": rows.iter().map(|r| serde_json::json!({
            "path": r.kind.name(), "p50_us": r.p50, "p99_us": r.p99, "p999_us": r.p999,
            "max_us": r.max, "count": r.count,
        })).collect::<Vec<_>>(),
        "bridge_added": added,
        "failed": failed,
        "machine": common::machine(serde_json::json!({})),
        "date": common::utc_now(),
    });
    // The bridges' own lines (stderr), kept beside the figures.
    for host in ["a", "b"] {
        let from = dir.join(format!("bridge-{host}.log"));
        let to = common::out_dir()?.join(format!("bridge_latency_bridge-{host}.log"));
        let _ = std::fs::copy(from, to);
    }
    let out = common::out_dir()?.join("bridge_latency.json");
    std::fs::write(&out, serde_json::to_string_pretty(&json)?)?;
    println!("wrote {}", out.display());
    if !failed.is_empty() {
        bail!("paths failed: {}", failed.join(", "));
    }
    Ok(())
}

/// `[bridge] poll_us` as the bridges run it.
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
