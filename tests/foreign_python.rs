//! A Python client, written only against the documented wire layout
//! (crates/protocol/LAYOUT.md, docs/foreign-clients.md), subscribes to a live run via
//! iceoryx2's Python bindings: `examples/python/subscribe_commands.py`.
//!
//! The bindings are a CI prerequisite (`.ci/run` installs them); without them
//! these tests fail rather than skip, so a missing foreign client is never
//! mistaken for a passing one.

#![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test

use testkit::*;

use protocol::Role;
use serde_json::Value;
use std::process::{Child, Command, Output, Stdio};

const SCRIPT: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/examples/python/subscribe_commands.py"
);

/// Panics with the install line when `python3` or its iceoryx2 bindings are
/// missing.
fn require_python_iceoryx2() {
    let ok = Command::new("python3")
        .args(["-c", "import iceoryx2"])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    assert!(
        ok,
        "python3 cannot `import iceoryx2`: install the bindings with \
         `python3 -m pip install \"iceoryx2==0.10.*\"` (.ci/run does)"
    );
}

fn python(args: &[&str]) -> Child {
    Command::new("python3")
        .arg(SCRIPT)
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn python3")
}

/// The script's JSON lines, after checking it exited 0.
fn samples(what: &str, out: Output) -> Vec<Value> {
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{what}: python exited {:?}\nstderr: {}\nstdout: {stdout}",
        out.status,
        String::from_utf8_lossy(&out.stderr),
    );
    stdout
        .lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("{what}: {e}: {l}")))
        .collect()
}

fn u(v: &Value, key: &str) -> u64 {
    v[key]
        .as_u64()
        .unwrap_or_else(|| panic!("{key} not a u64: {v}"))
}

fn f(v: &Value, key: &str) -> f64 {
    let x = v[key]
        .as_f64()
        .unwrap_or_else(|| panic!("{key} not a number: {v}"));
    assert!(x.is_finite(), "{key} not finite: {v}");
    x
}

/// seq and t_send_ns strictly increase (gaps allowed: safe overflow may drop).
fn assert_ordered(what: &str, got: &[Value]) {
    for w in got.windows(2) {
        assert!(
            u(&w[1], "seq") > u(&w[0], "seq"),
            "{what}: {} {}",
            w[0],
            w[1]
        );
        assert!(
            u(&w[1], "t_send_ns") > u(&w[0], "t_send_ns"),
            "{what}: {} {}",
            w[0],
            w[1]
        );
    }
    for s in got {
        assert!(u(s, "t_send_ns") <= u(s, "rx_ns"), "{what}: future {s}");
        assert_eq!(u(s, "pc_mode"), 1, "{what}: ptdpc on the wire: {s}");
    }
}

#[test]
fn python_prefix_matches_protocol() {
    require_python_iceoryx2();
    let long = "n".repeat(60);
    for namespace in ["telepass", "a/b", "a_b", "x-y.z", "wheel é ünï", &long] {
        let out = python(&["--namespace", namespace, "--print-prefix"])
            .wait_with_output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        assert_eq!(
            String::from_utf8_lossy(&out.stdout).trim_end(),
            protocol::namespace_prefix(namespace).unwrap(),
            "namespace {namespace:?}"
        );
    }
}

#[test]
fn python_subscriber_reads_live_samples() {
    require_python_iceoryx2();
    let dir = scratch("foreign_py");
    // Long enough for the Python start-up plus 200 commands and a few
    // 5 Hz feedback samples behind the 0.1 s backward delay.
    let config = det_config(&dir, 6.0, &[]);
    let namespace = ns("foreign_py");
    let watcher = Watcher::new(&namespace);
    let run = spawn_run(&config, &dir.join("out"), &namespace, "ptdpc");
    watcher.running(Role::Master, 100);

    // The script derives the iceoryx2 prefix from the namespace itself.
    let commands = python(&["--namespace", &namespace, "--count", "200"]);
    let feedback = python(&[
        "--namespace",
        &namespace,
        "--service",
        "feedback/shim_to_master",
        "--count",
        "3",
    ]);
    let commands = samples("commands", commands.wait_with_output().unwrap());
    let feedback = samples("feedback", feedback.wait_with_output().unwrap());
    let o = wait_output(run);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stdout));

    assert_eq!(commands.len(), 200);
    assert_ordered("commands", &commands);
    for c in &commands {
        assert!(f(c, "x_m_rad").abs() <= 0.5, "{c}");
        f(c, "v_m_rad_s");
        f(c, "energy_in_j");
        // Straight from the master: no shim stamps yet.
        let stamps = [
            u(c, "shim_rx_ns"),
            u(c, "shim_tx_ns"),
            u(c, "requested_delay_ns"),
        ];
        assert_eq!(stamps, [0, 0, 0], "{c}");
    }
    // Real data, not zeroed memory: the wheel follows the swerve.
    assert!(commands.iter().any(|c| f(c, "x_m_rad").abs() > 1e-4));

    assert_eq!(feedback.len(), 3);
    assert_ordered("feedback", &feedback);
    for s in &feedback {
        assert!(f(s, "x_a_rad").abs() <= 0.5, "{s}");
        f(s, "f_s_lbf");
        f(s, "x_sc_rad");
        // After the shim: stamped on the way through, in order.
        let (sent, rx, tx) = (u(s, "t_send_ns"), u(s, "shim_rx_ns"), u(s, "shim_tx_ns"));
        assert!(sent <= rx && rx <= tx && tx <= u(s, "rx_ns"), "{s}");
        assert_eq!(u(s, "requested_delay_ns"), 100_000_000, "{s}");
    }
}
