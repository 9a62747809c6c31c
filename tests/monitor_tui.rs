//! `telepass monitor` in a real pseudo-terminal: tmux (a private server,
//! one 80×24 window) runs the dashboard, started *before* the deployment,
//! against a live `telepass run`. The screen is read with `capture-pane`:
//! - first it says it waits for the namespace;
//! - then it shows the three processes running at their rates (master and
//!   slave ≈ 5 Hz; the shim wakes for its 1 kHz tick and for each release,
//!   so it reads 1–2 kHz);
//! - a kill -9 of the slave shows up as a restart: a new pid, `rst` 1 and a
//!   "slave restarted" event;
//! - `q` quits it (exit status 0), and nothing of the namespace is left.
//!
//! `--once --json` is checked against the same live run.

#![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test

use testkit::*;

use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

/// A tmux server of its own (`-L`), killed with its panes on drop, and its
/// socket file removed (the server leaves it behind).
struct Tmux {
    socket: String,
    socket_path: Option<std::path::PathBuf>,
}

impl Tmux {
    fn cmd(&self) -> Command {
        let mut c = Command::new("tmux");
        c.args(["-L", &self.socket]);
        c
    }

    /// One detached 80×24 session running `shell` (a `sh -c` line).
    fn start(socket: &str, shell: &str) -> Self {
        let mut t = Tmux {
            socket: socket.to_string(),
            socket_path: None,
        };
        let ok = t
            .cmd()
            .args([
                "-f",
                "/dev/null",
                "new-session",
                "-d",
                "-s",
                "mon",
                "-x",
                "80",
                "-y",
                "24",
            ])
            .arg(shell)
            .status()
            .expect("tmux (apt-get install tmux)");
        assert!(ok.success(), "tmux new-session failed");
        let path = t
            .cmd()
            .args(["display", "-p", "#{socket_path}"])
            .output()
            .unwrap();
        let path = String::from_utf8_lossy(&path.stdout).trim().to_string();
        t.socket_path = (!path.is_empty()).then(|| path.into());
        t
    }

    fn screen(&self) -> String {
        let o = self
            .cmd()
            .args(["capture-pane", "-p", "-t", "mon"])
            .output()
            .unwrap();
        String::from_utf8_lossy(&o.stdout).into_owned()
    }

    /// Polls the screen until `pred` holds; panics with the last screen.
    fn wait_screen(&self, what: &str, timeout: Duration, pred: impl Fn(&str) -> bool) -> String {
        let began = Instant::now();
        loop {
            let s = self.screen();
            if pred(&s) {
                return s;
            }
            assert!(
                began.elapsed() < timeout,
                "screen never showed {what} within {timeout:?}:\n{s}"
            );
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    fn keys(&self, keys: &str) {
        let ok = self
            .cmd()
            .args(["send-keys", "-t", "mon", keys])
            .status()
            .unwrap();
        assert!(ok.success());
    }
}

impl Drop for Tmux {
    fn drop(&mut self) {
        let _ = self
            .cmd()
            .arg("kill-server")
            .stderr(std::process::Stdio::null())
            .status();
        if let Some(p) = &self.socket_path {
            let _ = std::fs::remove_file(p);
        }
    }
}

/// A process row of the screen: (state, pid, rate Hz, restarts).
fn row(screen: &str, role: &str) -> Option<(String, u32, f64, u32)> {
    let line = screen
        .lines()
        .find(|l| l.trim_start_matches('│').starts_with(&format!("{role} ")))?;
    let f: Vec<&str> = line
        .trim_matches(|c: char| c == '│' || c.is_whitespace())
        .split_whitespace()
        .collect();
    // role state pid rate wake missed rejected wdog rst
    if f.len() < 9 {
        return None;
    }
    Some((
        f[1].to_string(),
        f[2].parse().ok()?,
        f[3].parse().ok()?,
        f[8].parse().ok()?,
    ))
}

fn at_rate(screen: &str, role: &str, lo: f64, hi: f64) -> bool {
    row(screen, role).is_some_and(|(state, _, hz, _)| state == "running" && (lo..=hi).contains(&hz))
}

fn exit_status(path: &Path) -> Option<String> {
    std::fs::read_to_string(path)
        .ok()
        .map(|s| s.trim().to_string())
}

#[test]
fn dashboard_follows_a_live_run_and_a_slave_restart() {
    let name = "monitor_tui";
    let dir = scratch(name);
    let config = det_config(&dir, 14.0, &[]);
    let out = dir.join("out");
    let namespace = ns(name);
    let status_file = dir.join("monitor.exit");
    let shell = format!(
        "{} monitor --namespace {namespace} --interval 250ms; echo $? > {}",
        bin(),
        status_file.display()
    );
    let tmux = Tmux::start(&format!("telepass-{namespace}"), &shell);
    tmux.wait_screen("the wait for the namespace", Duration::from_secs(10), |s| {
        s.contains(&format!("waiting for namespace \"{namespace}\""))
    });

    let run = KillOnDrop(Some(spawn_run(&config, &out, &namespace, "ptdpc")));
    let live = tmux.wait_screen(
        "three processes at their rates",
        Duration::from_secs(30),
        |s| {
            at_rate(s, "master", 900.0, 1100.0)
                && at_rate(s, "slave", 4.0, 6.0)
                // A shim cycle is every wake: its 1 kHz tick plus one per
                // release of a delayed sample (≈ 1 kHz of commands).
                && at_rate(s, "shim", 900.0, 2200.0)
        },
    );
    for hop in ["master→shim", "shim→slave", "slave→shim", "shim→master"] {
        assert!(live.contains(hop), "{hop} missing:\n{live}");
    }
    assert_eq!(live.lines().count(), 24, "not 24 rows:\n{live}");

    // The same run through `--once --json`.
    let o = telepass(&["monitor", "--namespace", &namespace, "--once", "--json"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    for role in ["master", "slave", "shim"] {
        assert_eq!(j["processes"][role]["state"], "running", "{j:#}");
    }
    let m_rate = j["processes"]["master"]["rate_hz"].as_f64().unwrap();
    assert!((900.0..=1100.0).contains(&m_rate), "{m_rate}");
    assert!(j["hops"]["master_to_shim"]["sent"].as_u64().unwrap() > 0);

    let (_, slave_pid, _, _) = row(&live, "slave").unwrap();
    signal(slave_pid, libc::SIGKILL);
    let after = tmux.wait_screen("the slave restarted", Duration::from_secs(20), |s| {
        row(s, "slave").is_some_and(|(_, pid, _, rst)| pid != slave_pid && rst == 1)
            && s.contains(&format!("slave restarted (pid {slave_pid} →"))
    });
    assert!(row(&after, "master").is_some_and(|r| r.3 == 0), "{after}");

    tmux.keys("q");
    let began = Instant::now();
    while exit_status(&status_file).is_none() {
        assert!(
            began.elapsed() < Duration::from_secs(10),
            "the monitor did not quit on q:\n{}",
            tmux.screen()
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    assert_eq!(exit_status(&status_file).as_deref(), Some("0"));
    drop(tmux);

    let o = run.wait();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stdout));
    assert_eq!(leftovers(&namespace), Vec::<std::path::PathBuf>::new());
}

#[test]
fn once_without_a_deployment_says_so() {
    let namespace = ns("monitor_absent");
    let o = telepass(&[
        "monitor",
        "--namespace",
        &namespace,
        "--once",
        "--json",
        "--wait",
        "300ms",
    ]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains(&format!("namespace {namespace:?} has no iceoryx2 node")),
        "{err}"
    );
    assert_eq!(leftovers(&namespace), Vec::<std::path::PathBuf>::new());
}

#[test]
fn a_monitor_whose_terminal_goes_away_exits() {
    let namespace = ns("monitor_hangup");
    let tmux = Tmux::start(
        &format!("telepass-{namespace}"),
        &format!("exec {} monitor --namespace {namespace}", bin()),
    );
    tmux.wait_screen("the wait for the namespace", Duration::from_secs(10), |s| {
        s.contains("waiting for namespace")
    });
    let o = tmux
        .cmd()
        .args(["list-panes", "-t", "mon", "-F", "#{pane_pid}"])
        .output()
        .unwrap();
    let pid: u32 = String::from_utf8_lossy(&o.stdout).trim().parse().unwrap();
    drop(tmux); // the server and its terminals go away
    let began = Instant::now();
    while Path::new(&format!("/proc/{pid}")).exists() {
        assert!(
            began.elapsed() < Duration::from_secs(10),
            "the monitor (pid {pid}) outlived its terminal"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    assert_eq!(leftovers(&namespace), Vec::<std::path::PathBuf>::new());
}
