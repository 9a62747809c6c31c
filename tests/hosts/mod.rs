//! Two emulated hosts on this machine for the bridge tests: each is a
//! network namespace with its own `/dev/shm` and iceoryx2 root
//! (`/tmp/iceoryx2`), bind-mounted from a folder of its own in every process
//! started on it, and the two are joined by a veth pair the test makes
//! itself (10.99.0.1 on A, 10.99.0.2 on B). Nothing crosses from one host to
//! the other except through the network, i.e. through the bridges.
//!
//! [`Hosts`] removes everything when dropped, also when the test failed:
//! it kills (by pid) every process still inside either namespace, deletes
//! the namespaces (which takes the veth with them) and the hosts' folders.
//! Processes are started with [`Host::spawn`]; [`Lines`] reads their stdout
//! so a test waits for what a process says (a bridge's peer line, a
//! heartbeat from `telepass status --follow`) instead of sleeping.

#![allow(dead_code, clippy::unwrap_used)] // each test file uses a subset

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc::{Receiver, channel};
use std::time::{Duration, Instant};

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

fn sh(cmd: &mut Command) {
    let out = cmd.output().expect("run ip");
    assert!(
        out.status.success(),
        "{cmd:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

fn ip(args: &[&str]) {
    sh(Command::new("ip").args(args));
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
                std::fs::create_dir_all(h.dir.join(sub)).unwrap();
            }
            ip(&["netns", "add", &h.netns]);
        }
        ip(&[
            "link",
            "add",
            &hosts.a.veth,
            "type",
            "veth",
            "peer",
            "name",
            &hosts.b.veth,
        ]);
        for h in [&hosts.a, &hosts.b] {
            ip(&["link", "set", &h.veth, "netns", &h.netns]);
            ip(&[
                "-n",
                &h.netns,
                "addr",
                "add",
                &format!("{}/24", h.ip),
                "dev",
                &h.veth,
            ]);
            ip(&["-n", &h.netns, "link", "set", &h.veth, "up"]);
            ip(&["-n", &h.netns, "link", "set", "lo", "up"]);
        }
        hosts
    }

    /// Takes the link down (`up` false) or up again, on host A's end.
    pub fn link(&self, up: bool) {
        let state = if up { "up" } else { "down" };
        ip(&["-n", &self.a.netns, "link", "set", &self.a.veth, state]);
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
        c.args([
            "netns",
            "exec",
            &self.netns,
            "sh",
            "-c",
            &mounts,
            "sh",
            program,
        ])
        .args(args);
        for (k, v) in &self.env {
            c.env(k, v);
        }
        c
    }

    /// Starts `telepass ARGS` on this host, stdout piped (stderr to `log`).
    pub fn spawn(&self, args: &[&str], log: &Path) -> Child {
        let err = std::fs::File::create(log).unwrap();
        self.command(testkit::bin(), args)
            .stdout(Stdio::piped())
            .stderr(err)
            .spawn()
            .expect("spawn on host")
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

    /// The first line from now on that satisfies `pred`, or a panic after
    /// `timeout` (naming `what` and the lines seen).
    pub fn wait_for(
        &mut self,
        what: &str,
        timeout: Duration,
        pred: impl Fn(&str) -> bool,
    ) -> String {
        let deadline = Instant::now() + timeout;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            match self.rx.recv_timeout(left) {
                Ok(l) => {
                    self.seen.push(l.clone());
                    if pred(&l) {
                        return l;
                    }
                }
                Err(_) => panic!(
                    "no {what} within {timeout:?}; last lines:\n{}",
                    self.seen[self.seen.len().saturating_sub(20)..].join("\n")
                ),
            }
        }
    }

    /// Whether a line satisfying `pred` comes within `within` (false: none).
    pub fn comes(&mut self, within: Duration, pred: impl Fn(&str) -> bool) -> bool {
        let deadline = Instant::now() + within;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            match self.rx.recv_timeout(left) {
                Ok(l) => {
                    self.seen.push(l.clone());
                    if pred(&l) {
                        return true;
                    }
                }
                Err(_) => return false,
            }
        }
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
        if let Some(s) = child.try_wait().unwrap() {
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
    let base = concat!(env!("CARGO_MANIFEST_DIR"), "/rt-config/deterministic.toml");
    let text = std::fs::read_to_string(base).unwrap();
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
        "{base} has no recovery_samples line"
    );
    out.push_str(&format!("\n[deploy]\nbridged = true\n{deploy}\n{extra}\n"));
    let path = dir.join("experiment.toml");
    std::fs::write(&path, out).unwrap();
    path
}

/// `telepass account --json` of the result folders.
pub fn account(config: &Path, dirs: &[&Path]) -> serde_json::Value {
    let mut c = Command::new(testkit::bin());
    c.args(["account", "--json", "--config", config.to_str().unwrap()]);
    for d in dirs {
        c.arg(d);
    }
    let out = c.output().unwrap();
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
        panic!(
            "account: {e}: {}{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        )
    });
    v
}

/// The hop named `name` of an account verdict.
pub fn hop<'a>(v: &'a serde_json::Value, name: &str) -> &'a serde_json::Value {
    v["hops"]
        .as_array()
        .unwrap()
        .iter()
        .find(|h| h["hop"] == name)
        .unwrap_or_else(|| panic!("no hop {name} in {v}"))
}

/// A process's result JSON.
pub fn result(dir: &Path, role: &str) -> serde_json::Value {
    let path = dir.join(format!("{role}-0.json"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap()
}

/// A bridge started on `host`, after it printed its start line.
pub fn start_bridge(host: &Host, args: &[&str], log: &Path) -> (Child, Lines) {
    let mut child = host.spawn(args, log);
    let mut lines = Lines::tee(&mut child, Some(log.with_extension("out")));
    lines.wait_for("the bridge's start line", Duration::from_secs(30), |l| {
        l.starts_with("bridge: namespace")
    });
    (child, lines)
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

/// `&str` views of an argument vector, for [`Host::spawn`].
pub fn argv(v: &[String]) -> Vec<&str> {
    v.iter().map(String::as_str).collect()
}

/// `telepass bridge` arguments: `flag` (`--listen` or `--connect`) with
/// `peer`'s TCP endpoint.
pub fn bridge_args(namespace: &str, config: &str, flag: &str, peer: &Host) -> Vec<String> {
    ["bridge", "--namespace", namespace, "--config", config, flag]
        .iter()
        .map(|s| s.to_string())
        .chain([peer.endpoint("tcp")])
        .collect()
}

/// `telepass master|slave|shim` arguments (ptdpc) with results in `dir`.
pub fn side_args(role: &str, config: &str, namespace: &str, dir: &Path) -> Vec<String> {
    [
        role,
        "--config",
        config,
        "--namespace",
        namespace,
        "--pc",
        "ptdpc",
        "--result-dir",
    ]
    .iter()
    .map(|s| s.to_string())
    .chain([dir.display().to_string()])
    .collect()
}
