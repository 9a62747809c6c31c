//! Two emulated hosts on this machine for the bridge tests and
//! `benches/bridge_latency.rs`: each is a network namespace with its own
//! `/dev/shm` and iceoryx2 root (`/tmp/iceoryx2`), bind-mounted from a
//! folder of its own in every process started on it, and the two are joined
//! by a veth pair made here (10.99.0.1 on A, 10.99.0.2 on B). Nothing
//! crosses from one host to the other except through the network, i.e.
//! through the bridges.
//!
//! [`Hosts`] removes everything when dropped, also when the test failed: it
//! kills (by pid) every process still inside either namespace, deletes the
//! namespaces (which takes the veth with them) and the hosts' folders.
//! Processes are started with [`Host::spawn`]; [`Lines`] reads their stdout
//! so a test waits for what a process says (a bridge's peer line, a
//! heartbeat from `telepass status --follow`) instead of sleeping.
//! [`Bridges`] is one `telepass bridge` per host, connected; [`certificates`]
//! makes the mutual-TLS files (openssl CLI) for them.
//!
//! Needs root and `ip(8)`; the openssl CLI for [`certificates`].

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc::{Receiver, channel};
use std::time::{Duration, Instant};

use crate::bin;

/// The bridge port on either host.
pub const PORT: u16 = 7447;

/// One emulated host.
#[derive(Debug)]
pub struct Host {
    pub label: char,
    /// Network namespace.
    pub netns: String,
    /// Its veth end.
    pub veth: String,
    pub ip: &'static str,
    /// Backing folder of the host's `/dev/shm` (`shm/`) and iceoryx2 root (`iox/`).
    pub dir: PathBuf,
    /// Extra environment of every process on the host.
    pub env: Vec<(String, String)>,
}

/// Both hosts and the link between them.
#[derive(Debug)]
pub struct Hosts {
    pub a: Host,
    pub b: Host,
}

fn ip(args: &[&str]) {
    let out = Command::new("ip")
        .args(args)
        .output()
        .expect("run ip(8) (package iproute2)");
    assert!(
        out.status.success(),
        "ip {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

impl Hosts {
    /// Makes hosts A and B for the test `name` (unique with the pid).
    pub fn new(name: &str) -> Hosts {
        let tag = format!("{}{}", std::process::id(), name);
        // veth names hold 15 bytes: a short hash of the tag.
        let h = tag.bytes().fold(0xcbf2_9ce4_u32, |h, b| {
            (h ^ u32::from(b)).wrapping_mul(0x0100_0193)
        });
        let host = |label: char, ip: &'static str| {
            let lower = label.to_ascii_lowercase();
            Host {
                label,
                netns: format!("tp_{tag}_{label}"),
                veth: format!("tpv{h:08x}{lower}"),
                ip,
                // Under /dev/shm: tmpfs, like the real one, and flagged by
                // .ci/check-leftovers (tp_ prefix) should a test leak it.
                dir: PathBuf::from(format!("/dev/shm/tp_host_{tag}_{label}")),
                env: Vec::new(),
            }
        };
        let hosts = Hosts {
            a: host('A', "10.99.0.1"),
            b: host('B', "10.99.0.2"),
        };
        for h in [&hosts.a, &hosts.b] {
            for sub in ["shm", "iox"] {
                let d = h.dir.join(sub);
                std::fs::create_dir_all(&d)
                    .unwrap_or_else(|e| panic!("create {}: {e}", d.display()));
            }
            ip(&["netns", "add", &h.netns]);
        }
        let (va, vb) = (&hosts.a.veth, &hosts.b.veth);
        ip(&["link", "add", va, "type", "veth", "peer", "name", vb]);
        for h in [&hosts.a, &hosts.b] {
            let (ns, veth) = (h.netns.as_str(), h.veth.as_str());
            ip(&["link", "set", veth, "netns", ns]);
            let addr = format!("{}/24", h.ip);
            ip(&["-n", ns, "addr", "add", &addr, "dev", veth]);
            ip(&["-n", ns, "link", "set", veth, "up"]);
            ip(&["-n", ns, "link", "set", "lo", "up"]);
        }
        hosts
    }

    /// Takes the link down (`up` false) or up again, on host A's end.
    pub fn link(&self, up: bool) {
        let state = if up { "up" } else { "down" };
        ip(&["-n", &self.a.netns, "link", "set", &self.a.veth, state]);
    }

    /// Asserts that neither host's `/dev/shm` nor iceoryx2 root holds
    /// anything (the processes stopped have cleaned up).
    pub fn assert_clean(&self) {
        for host in [&self.a, &self.b] {
            assert_eq!(
                host.leftovers(),
                Vec::<PathBuf>::new(),
                "host {}",
                host.label
            );
        }
    }
}

impl Host {
    /// `ip netns exec` with the host's own /dev/shm and iceoryx2 root.
    pub fn command(&self, program: &str, args: &[&str]) -> Command {
        let mounts = format!(
            "mkdir -p /tmp/iceoryx2 && mount --bind {iox} /tmp/iceoryx2 && \
             mount --bind {shm} /dev/shm && exec \"$@\"",
            iox = self.dir.join("iox").display(),
            shm = self.dir.join("shm").display(),
        );
        let mut c = Command::new("ip");
        c.args(["netns", "exec", &self.netns, "sh", "-c", &mounts])
            .args(["sh", program])
            .args(args);
        for (k, v) in &self.env {
            c.env(k, v);
        }
        c
    }

    /// Starts `telepass ARGS` on this host, stdout piped (stderr to `log`).
    pub fn spawn<S: AsRef<str>>(&self, args: &[S], log: &Path) -> Child {
        let err =
            std::fs::File::create(log).unwrap_or_else(|e| panic!("create {}: {e}", log.display()));
        let args: Vec<&str> = args.iter().map(AsRef::as_ref).collect();
        self.command(bin(), &args)
            .stdout(Stdio::piped())
            .stderr(err)
            .spawn()
            .unwrap_or_else(|e| panic!("spawn telepass {args:?} on host {}: {e}", self.label))
    }

    /// The bridge endpoint of this host.
    pub fn endpoint(&self, scheme: &str) -> String {
        format!("{scheme}/{}:{PORT}", self.ip)
    }

    /// Files still in the host's /dev/shm or iceoryx2 root (skeleton folders aside).
    pub fn leftovers(&self) -> Vec<PathBuf> {
        let mut found = Vec::new();
        let mut stack = vec![self.dir.join("shm"), self.dir.join("iox")];
        while let Some(d) = stack.pop() {
            for e in std::fs::read_dir(&d).into_iter().flatten().flatten() {
                let p = e.path();
                if p.is_dir() {
                    stack.push(p.clone());
                    let skeleton = ["nodes", "services", "tests"]
                        .iter()
                        .any(|s| p == self.dir.join("iox").join(s));
                    if !skeleton {
                        found.push(p);
                    }
                } else {
                    found.push(p);
                }
            }
        }
        found
    }

    fn pids(&self) -> Vec<i32> {
        let out = Command::new("ip")
            .args(["netns", "pids", &self.netns])
            .output()
            .map(|o| String::from_utf8_lossy(&o.stdout).into_owned())
            .unwrap_or_default();
        out.split_whitespace()
            .filter_map(|p| p.parse().ok())
            .collect()
    }
}

impl Drop for Hosts {
    fn drop(&mut self) {
        for h in [&self.a, &self.b] {
            // What the test started and did not reap (a failed assertion).
            for pid in h.pids() {
                // SAFETY: kill takes a pid and a signal number only.
                unsafe { libc::kill(pid, libc::SIGKILL) };
            }
        }
        for h in [&self.a, &self.b] {
            let began = Instant::now();
            while !h.pids().is_empty() && began.elapsed() < Duration::from_secs(5) {
                std::thread::sleep(Duration::from_millis(10));
            }
            let _ = Command::new("ip").args(["netns", "del", &h.netns]).status();
            let _ = std::fs::remove_dir_all(&h.dir);
        }
    }
}

/// A process's stdout, line by line, from a reader thread.
#[derive(Debug)]
pub struct Lines {
    rx: Receiver<String>,
    pub seen: Vec<String>,
}

impl Lines {
    pub fn of(child: &mut Child) -> Lines {
        Self::tee(child, None)
    }

    /// As [`Lines::of`], also appending every line to `copy` (kept with a
    /// failed test's scratch folder).
    pub fn tee(child: &mut Child, copy: Option<PathBuf>) -> Lines {
        use std::io::Write;
        let out = child.stdout.take().expect("stdout piped");
        let (tx, rx) = channel();
        std::thread::spawn(move || {
            let mut file = copy.and_then(|p| std::fs::File::create(p).ok());
            for line in BufReader::new(out).lines().map_while(Result::ok) {
                if let Some(f) = file.as_mut() {
                    let _ = writeln!(f, "{line}");
                }
                // Keep draining when nobody listens any more: a closed pipe
                // would fail the process's next line.
                let _ = tx.send(line);
            }
        });
        Lines {
            rx,
            seen: Vec::new(),
        }
    }

    /// The first line from now on that satisfies `pred` within `within`.
    fn next_matching(&mut self, within: Duration, pred: impl Fn(&str) -> bool) -> Option<String> {
        let deadline = Instant::now() + within;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            let l = self.rx.recv_timeout(left).ok()?;
            self.seen.push(l.clone());
            if pred(&l) {
                return Some(l);
            }
        }
    }

    /// The first line from now on that satisfies `pred`, or a panic after
    /// `timeout` (naming `what` and the lines seen).
    pub fn wait_for(
        &mut self,
        what: &str,
        timeout: Duration,
        pred: impl Fn(&str) -> bool,
    ) -> String {
        self.next_matching(timeout, pred).unwrap_or_else(|| {
            panic!(
                "no {what} within {timeout:?}; last lines:\n{}",
                self.seen[self.seen.len().saturating_sub(20)..].join("\n")
            )
        })
    }

    /// Whether a line satisfying `pred` comes within `within` (false: none).
    pub fn comes(&mut self, within: Duration, pred: impl Fn(&str) -> bool) -> bool {
        self.next_matching(within, pred).is_some()
    }

    /// Takes in what the process has said so far, waiting for nothing more.
    pub fn catch_up(&mut self) -> &[String] {
        while let Ok(l) = self.rx.try_recv() {
            self.seen.push(l);
        }
        &self.seen
    }

    /// Everything said so far and until the process closes stdout.
    pub fn rest(&mut self) -> Vec<String> {
        while let Ok(l) = self.rx.recv_timeout(Duration::from_secs(10)) {
            self.seen.push(l);
        }
        self.seen.clone()
    }
}

/// A heartbeat line of `telepass status --follow`.
pub fn beat(line: &str) -> Option<serde_json::Value> {
    serde_json::from_str::<serde_json::Value>(line)
        .ok()
        .filter(|v| v.get("role").is_some())
}

/// Whether `line` is a heartbeat of `role` in one of `states`.
pub fn is_beat(line: &str, role: &str, states: &[&str]) -> bool {
    beat(line).is_some_and(|v| v["role"] == role && states.iter().any(|s| v["state"] == *s))
}

/// Waits for `child` to exit, killing it (by pid) after `timeout`.
pub fn wait_exit(child: &mut Child, what: &str, timeout: Duration) -> std::process::ExitStatus {
    let deadline = Instant::now() + timeout;
    loop {
        if let Some(s) = child
            .try_wait()
            .unwrap_or_else(|e| panic!("wait for {what}: {e}"))
        {
            return s;
        }
        if Instant::now() > deadline {
            let _ = child.kill();
            panic!("{what} did not exit within {timeout:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Stops a bridge (or any telepass process) with SIGINT and reaps it.
pub fn interrupt(child: &mut Child, what: &str) {
    // SAFETY: kill takes a pid and a signal number only.
    unsafe { libc::kill(child.id() as i32, libc::SIGINT) };
    let s = wait_exit(child, what, Duration::from_secs(10));
    assert!(s.success(), "{what} exited {s:?}");
}

/// rt-config/deterministic.toml for `duration_s`, placed by `deploy`
/// (`[deploy]` keys as TOML lines) with `extra` appended, written into `dir`.
pub fn bridged_config(dir: &Path, duration_s: f64, deploy: &str, extra: &str) -> PathBuf {
    let base = crate::preset("deterministic");
    let text =
        std::fs::read_to_string(&base).unwrap_or_else(|e| panic!("read {}: {e}", base.display()));
    let mut out = String::new();
    for line in text.lines() {
        if line.starts_with("duration_s") {
            out.push_str(&format!("duration_s = {duration_s}\n"));
        } else if line.starts_with("recovery_samples") {
            // As rt-config/rt-box.toml, the two-host preset.
            out.push_str("recovery_samples = 2\n");
        } else {
            out.push_str(line);
            out.push('\n');
        }
    }
    assert!(
        out.contains("recovery_samples = 2"),
        "{} has no recovery_samples line",
        base.display()
    );
    out.push_str(&format!("\n[deploy]\nbridged = true\n{deploy}\n{extra}\n"));
    let path = dir.join("experiment.toml");
    std::fs::write(&path, out).unwrap_or_else(|e| panic!("write {}: {e}", path.display()));
    path
}

/// `telepass account --json` of the result folders.
pub fn account(config: &Path, dirs: &[&Path]) -> serde_json::Value {
    let mut c = Command::new(bin());
    c.args(["account", "--json", "--config"]).arg(config);
    for d in dirs {
        c.arg(d);
    }
    let out = c.output().expect("run telepass account");
    serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
        panic!(
            "account: {e}: {}{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        )
    })
}

/// The hop named `name` of an account verdict.
pub fn hop<'a>(v: &'a serde_json::Value, name: &str) -> &'a serde_json::Value {
    v["hops"]
        .as_array()
        .unwrap_or_else(|| panic!("no hops in {v}"))
        .iter()
        .find(|h| h["hop"] == name)
        .unwrap_or_else(|| panic!("no hop {name} in {v}"))
}

/// A process's result JSON (its first incarnation's).
pub fn result(dir: &Path, role: &str) -> serde_json::Value {
    let path = dir.join(format!("{role}-0.json"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// Frames the bridges reported dropped (`bridge: N inbound frame(s)
/// dropped …` lines), summed over the bridge logs (`bridge-*.log`) in `dir`.
pub fn reported_drops(dir: &Path) -> u64 {
    std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("read {}: {e}", dir.display()))
        .flatten()
        .filter(|e| {
            let n = e.file_name().to_string_lossy().into_owned();
            n.starts_with("bridge-") && n.ends_with(".log")
        })
        .map(|e| {
            std::fs::read_to_string(e.path())
                .unwrap_or_default()
                .lines()
                .filter_map(|l| {
                    l.strip_prefix("bridge: ")?
                        .split_once(" inbound frame(s) dropped")?
                        .0
                        .parse::<u64>()
                        .ok()
                })
                .sum::<u64>()
        })
        .sum()
}

/// A bridge started on `host`, after it printed its start line; its stdout
/// is copied to `log` with the extension `out`.
pub fn start_bridge<S: AsRef<str>>(host: &Host, args: &[S], log: &Path) -> (Child, Lines) {
    let mut child = host.spawn(args, log);
    let mut lines = Lines::tee(&mut child, Some(log.with_extension("out")));
    lines.wait_for("the bridge's start line", Duration::from_secs(30), |l| {
        l.starts_with("bridge: namespace")
    });
    (child, lines)
}

/// Whether `line` is a bridge's line that a peer connected.
pub fn peer_connected(line: &str) -> bool {
    line.contains("bridge: peer") && line.contains("connected")
}

/// One `telepass bridge` per host for a namespace: B listens, A connects to
/// B (over TCP, or TLS with [`Bridges::start_each`]), started in that order
/// and returned once A has its peer. Their stderr goes to
/// `bridge-a.log`/`bridge-b.log` in the test's folder.
#[derive(Debug)]
pub struct Bridges {
    pub a: Child,
    pub b: Child,
    pub a_lines: Lines,
    pub b_lines: Lines,
    /// The arguments each was started with (to start one again).
    pub a_args: Vec<String>,
    pub b_args: Vec<String>,
}

impl Bridges {
    /// Starts both for `namespace` and `config`, each with `extra`
    /// arguments; panics unless A connects within `connect_timeout`.
    pub fn start(
        h: &Hosts,
        namespace: &str,
        config: &str,
        extra: &[String],
        dir: &Path,
        connect_timeout: Duration,
    ) -> Bridges {
        Self::start_each(
            h,
            namespace,
            [config, config],
            "tcp",
            extra,
            dir,
            connect_timeout,
        )
    }

    /// As [`start`](Self::start) with a config per host (`[a, b]`, e.g. each
    /// with its own TLS files) and the endpoints' `scheme` (`tcp`, `tls`).
    pub fn start_each(
        h: &Hosts,
        namespace: &str,
        configs: [&str; 2],
        scheme: &str,
        extra: &[String],
        dir: &Path,
        connect_timeout: Duration,
    ) -> Bridges {
        let to_b = h.b.endpoint(scheme);
        let args = |config: &str, flag: &str| {
            let mut v = bridge_args(namespace, config, flag, &to_b);
            v.extend_from_slice(extra);
            v
        };
        let (b_args, a_args) = (args(configs[1], "--listen"), args(configs[0], "--connect"));
        let (b, b_lines) = start_bridge(&h.b, &b_args, &dir.join("bridge-b.log"));
        let (a, mut a_lines) = start_bridge(&h.a, &a_args, &dir.join("bridge-a.log"));
        a_lines.wait_for("A's peer", connect_timeout, peer_connected);
        Bridges {
            a,
            b,
            a_lines,
            b_lines,
            a_args,
            b_args,
        }
    }

    /// Stops both with SIGINT (they must exit cleanly).
    pub fn interrupt(&mut self) {
        interrupt(&mut self.a, "bridge A");
        interrupt(&mut self.b, "bridge B");
    }
}

/// `telepass status --follow` on `host`, once it listens.
pub fn start_status(host: &Host, namespace: &str, log: &Path) -> (Child, Lines) {
    let mut child = host.spawn(&["status", "--follow", "--namespace", namespace], log);
    let mut lines = Lines::of(&mut child);
    lines.wait_for("the status watcher", Duration::from_secs(30), |l| {
        l.contains("\"listening\"")
    });
    (child, lines)
}

/// `telepass bridge` arguments: `flag` (`--listen` or `--connect`) with
/// `endpoint` (e.g. [`Host::endpoint`]).
pub fn bridge_args(namespace: &str, config: &str, flag: &str, endpoint: &str) -> Vec<String> {
    let args = ["bridge", "--namespace", namespace, "--config", config, flag];
    args.iter()
        .map(|s| s.to_string())
        .chain([endpoint.to_string()])
        .collect()
}

/// `telepass master|slave|shim` arguments (ptdpc) with results in `dir`.
pub fn side_args(role: &str, config: &str, namespace: &str, dir: &Path) -> Vec<String> {
    let args = [role, "--config", config, "--namespace", namespace];
    args.iter()
        .chain(&["--pc", "ptdpc", "--result-dir"])
        .map(|s| s.to_string())
        .chain([dir.display().to_string()])
        .collect()
}

/// Starts `role` of `namespace` on `host` with [`side_args`] (results in
/// `results`, stderr in `dir/ROLE.log`), the master with `--start-now`.
pub fn spawn_side(
    host: &Host,
    role: &str,
    config: &str,
    namespace: &str,
    results: &Path,
    dir: &Path,
) -> Child {
    let mut args = side_args(role, config, namespace, results);
    if role == "master" {
        args.push("--start-now".into());
    }
    host.spawn(&args, &dir.join(format!("{role}.log")))
}

/// Mutual-TLS files for the bridges in `dir` (openssl CLI): a CA `ca`, a
/// certificate per host signed by it (`host-a`, `host-b`, for the hosts'
/// IPs), and a rogue CA `rogue-ca` with a certificate `rogue` for host A's
/// IP signed by it. Each NAME as `NAME.pem` and `NAME.key`.
pub fn certificates(dir: &Path, h: &Hosts) {
    std::fs::create_dir_all(dir).unwrap_or_else(|e| panic!("create {}: {e}", dir.display()));
    ca(dir, "ca");
    ca(dir, "rogue-ca");
    leaf(dir, "host-a", h.a.ip, "ca");
    leaf(dir, "host-b", h.b.ip, "ca");
    leaf(dir, "rogue", h.a.ip, "rogue-ca");
}

fn openssl(dir: &Path, args: &[&str]) {
    let out = Command::new("openssl")
        .current_dir(dir)
        .args(args)
        .output()
        .expect("the openssl CLI (package openssl)");
    assert!(
        out.status.success(),
        "openssl {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// `openssl req` arguments for a new P-256 key `name.key` with subject `CN=name`.
fn new_key(name: &str) -> Vec<String> {
    let args = ["-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:prime256v1"];
    args.iter()
        .map(|s| s.to_string())
        .chain(["-nodes".into(), "-keyout".into(), format!("{name}.key")])
        .chain(["-subj".into(), format!("/CN={name}")])
        .collect()
}

/// A self-signed CA `name`.pem/.key in `dir`.
fn ca(dir: &Path, name: &str) {
    let mut args = vec!["req".to_string(), "-x509".into()];
    args.extend(new_key(name));
    let out = format!("{name}.pem");
    args.extend(["-out", &out, "-days", "2"].map(String::from));
    for ext in [
        "basicConstraints=critical,CA:TRUE",
        "keyUsage=critical,keyCertSign,cRLSign",
    ] {
        args.extend(["-addext".to_string(), ext.to_string()]);
    }
    openssl(dir, &args.iter().map(String::as_str).collect::<Vec<_>>());
}

/// `name`.pem/.key in `dir`, for `ip`, signed by the CA `by`.
fn leaf(dir: &Path, name: &str, ip: &str, by: &str) {
    let ext = format!("{name}.ext");
    let ext_path = dir.join(&ext);
    std::fs::write(
        &ext_path,
        format!(
            "basicConstraints=critical,CA:FALSE\nkeyUsage=critical,digitalSignature\n\
             extendedKeyUsage=serverAuth,clientAuth\nsubjectAltName=IP:{ip}\n"
        ),
    )
    .unwrap_or_else(|e| panic!("write {}: {e}", ext_path.display()));
    let csr = format!("{name}.csr");
    let mut req = vec!["req".to_string()];
    req.extend(new_key(name));
    req.extend(["-out".to_string(), csr.clone()]);
    openssl(dir, &req.iter().map(String::as_str).collect::<Vec<_>>());
    let (ca_pem, ca_key, pem) = (
        format!("{by}.pem"),
        format!("{by}.key"),
        format!("{name}.pem"),
    );
    openssl(
        dir,
        &[
            "x509",
            "-req",
            "-in",
            &csr,
            "-CA",
            &ca_pem,
            "-CAkey",
            &ca_key,
            "-set_serial",
            "1",
            "-days",
            "2",
            "-extfile",
            &ext,
            "-out",
            &pem,
        ],
    );
}

/// The frames a bridge reported lost between the bridges, per service, in
/// `text` (its stderr).
pub fn lost_between_bridges(text: &str) -> Vec<(String, u64)> {
    text.lines()
        .filter_map(|l| {
            let (n, rest) = l.strip_prefix("bridge: ")?.split_once(" frame(s) of ")?;
            let (service, _) = rest.split_once(" lost between the bridges")?;
            Some((service.to_string(), n.parse().ok()?))
        })
        .collect()
}

/// The lost seq ranges of hop `name` in `telepass account`'s verdict.
pub fn lost_seqs(v: &serde_json::Value, name: &str) -> Vec<[u64; 2]> {
    hop(v, name)["lost_seqs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|q| [q[0].as_u64().unwrap(), q[1].as_u64().unwrap()])
        .collect()
}

/// The seq ranges a bridge said its own backlog may have lost, per service,
/// in `text` (its stderr).
pub fn lost_in_backlog(text: &str) -> Vec<(String, Vec<[u64; 2]>)> {
    text.lines()
        .filter_map(|l| {
            let (_, rest) = l
                .strip_prefix("bridge: up to ")?
                .split_once(" sample(s) of ")?;
            let (service, rest) = rest.split_once(" lost in this bridge's backlog")?;
            let (_, seqs) = rest.split_once(": seqs ")?;
            let (seqs, _) = seqs.split_once(" (")?;
            let ranges = seqs
                .split(", ")
                .map(|r| {
                    let (a, b) = r.split_once("..")?;
                    Some([a.parse().ok()?, b.parse().ok()?])
                })
                .collect::<Option<Vec<_>>>()?;
            Some((service.to_string(), ranges))
        })
        .collect()
}

/// How many seqs of `lost` (ranges) fall inside any of `said` (ranges).
pub fn overlap(lost: &[[u64; 2]], said: &[[u64; 2]]) -> u64 {
    lost.iter()
        .flat_map(|l| said.iter().map(move |s| (l, s)))
        .map(|(l, s)| (l[1].min(s[1]) + 1).saturating_sub(l[0].max(s[0])))
        .sum()
}

/// Sends `sig` to `child`.
pub fn signal(child: &Child, sig: libc::c_int) {
    // SAFETY: kill takes a pid and a signal number only.
    assert_eq!(unsafe { libc::kill(child.id() as i32, sig) }, 0);
}

/// Both bridges' stderr so far (`bridge-a.log`, `bridge-b.log`).
pub fn bridge_logs(dir: &Path) -> [String; 2] {
    ["a", "b"].map(|h| std::fs::read_to_string(dir.join(format!("bridge-{h}.log"))).unwrap())
}
