//! Mutual TLS between the bridges (see `testkit::hosts` for the two hosts).
//! The test makes its own certificates with the openssl CLI
//! (`testkit::hosts::certificates`): a CA, one certificate per host signed
//! by it, and a rogue certificate signed by another CA. Host B's bridge
//! listens on `tls/`; a master runs on host A and publishes its heartbeats
//! there. Then, from host A:
//! - a peer that trusts our CA (so it can check B) but presents the rogue
//!   certificate cannot connect, and none of host A's samples reach host B;
//! - a peer speaking plain TCP to the TLS port cannot either;
//! - the peer with host A's certificate connects, and the master's
//!   heartbeats do reach host B: what the first two could not carry is
//!   exactly what the path carries once the right peer is on it.

#![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test

use testkit::hosts::*;
use testkit::{ns, scratch, set};

use std::path::{Path, PathBuf};
use std::time::Duration;

/// The bridged config in `dir/name/`, with `[bridge]` TLS files (relative
/// to that folder) when `tls` names the trusted CA and this peer's certificate.
fn config(dir: &Path, name: &str, tls: Option<(&str, &str)>) -> PathBuf {
    let sub = dir.join(name);
    std::fs::create_dir_all(&sub).unwrap();
    let extra = match tls {
        Some((ca, cert)) => format!(
            "[bridge]\ntls_root_ca = \"../tls/{ca}.pem\"\ntls_cert = \"../tls/{cert}.pem\"\n\
             tls_key = \"../tls/{cert}.key\"\n"
        ),
        None => String::new(),
    };
    let path = bridged_config(&sub, 30.0, "shim = \"none\"", &extra);
    // The master waits for its start for the whole test.
    let text = std::fs::read_to_string(&path).unwrap();
    std::fs::write(&path, set(&text, "runtime", "startup_timeout_s", "60.0")).unwrap();
    path
}

/// `telepass bridge` arguments with the config `cfg`.
fn bridge(cfg: &Path, namespace: &str, flag: &str, endpoint: &str) -> Vec<String> {
    bridge_args(namespace, cfg.to_str().unwrap(), flag, endpoint)
}

/// A bridge started on `host` that says it runs with mutual TLS.
fn start_tls_bridge(host: &Host, args: &[String], log: &Path) -> (std::process::Child, Lines) {
    let (child, mut lines) = start_bridge(host, args, log);
    let said = lines.wait_for("the bridge's TLS line", Duration::from_secs(10), |l| {
        l.contains("mutual TLS") || l.contains("unauthenticated")
    });
    assert!(
        said.contains("bridge: mutual TLS"),
        "host {}: {said}",
        host.label
    );
    (child, lines)
}

/// Lets a peer that cannot get in try for `tries_s` seconds (by its own
/// retry lines), then checks that it never had a peer, that host B's bridge
/// never saw one, and that no heartbeat of host A's master reached host B.
fn refused(
    h: &Hosts,
    args: &[String],
    log: &Path,
    what: &str,
    b_lines: &mut Lines,
    b_status: &mut Lines,
) {
    let (mut peer, mut lines) = start_bridge(&h.a, args, log);
    lines.wait_for(
        &format!("{what}: its retry lines"),
        Duration::from_secs(30),
        |l| l.contains("no peer connected") && l.contains("4 s so far"),
    );
    interrupt(&mut peer, what);
    let said = lines.rest();
    assert!(
        !said.iter().any(|l| l.contains("bridge: peer")),
        "{what} got a peer: {said:?}"
    );
    // Everything host B's bridge and watcher said so far.
    let said = b_lines.catch_up();
    assert!(
        !said.iter().any(|l| l.contains("bridge: peer")),
        "host B's bridge had a peer with {what} on the other end: {said:?}"
    );
    assert!(
        !b_status
            .catch_up()
            .iter()
            .any(|l| beat(l).is_some_and(|v| v["role"] == "master")),
        "{what}: host A's master reached host B"
    );
}

#[test]
fn only_a_peer_with_a_certificate_of_the_ca_gets_in_and_nothing_else_crosses() {
    let h = Hosts::new("tls");
    let dir = scratch("tls");
    certificates(&dir.join("tls"), &h);
    let cfg_a = config(&dir, "a", Some(("ca", "host-a")));
    let cfg_b = config(&dir, "b", Some(("ca", "host-b")));
    // Trusts our CA (so it can check host B), but its own certificate is not ours.
    let cfg_rogue = config(&dir, "rogue", Some(("ca", "rogue")));
    let cfg_plain = config(&dir, "plain", None);
    let namespace = ns("tls");

    let to_b_tls = h.b.endpoint("tls");
    let (mut bb, mut b_lines) = start_tls_bridge(
        &h.b,
        &bridge(&cfg_b, &namespace, "--listen", &to_b_tls),
        &dir.join("bridge-b.log"),
    );
    let (mut st_b, mut b_status) = start_status(&h.b, &namespace, &dir.join("status-b.log"));
    let (mut st_a, mut a_status) = start_status(&h.a, &namespace, &dir.join("status-a.log"));
    let res = dir.join("res");
    let master_args = side_args("master", cfg_a.to_str().unwrap(), &namespace, &res);
    let mut master = h.a.spawn(&master_args, &dir.join("master.log"));
    // The master publishes on host A before anyone tries to carry it.
    a_status.wait_for("the master on A", Duration::from_secs(30), |l| {
        beat(l).is_some_and(|v| v["role"] == "master")
    });

    refused(
        &h,
        &bridge(&cfg_rogue, &namespace, "--connect", &to_b_tls),
        &dir.join("bridge-rogue.log"),
        "the peer with a rogue certificate",
        &mut b_lines,
        &mut b_status,
    );
    refused(
        &h,
        &bridge(&cfg_plain, &namespace, "--connect", &h.b.endpoint("tcp")),
        &dir.join("bridge-plain.log"),
        "the plain TCP peer",
        &mut b_lines,
        &mut b_status,
    );

    // The right certificate: connected, and the master's heartbeats cross.
    let (mut ba, mut a_lines) = start_tls_bridge(
        &h.a,
        &bridge(&cfg_a, &namespace, "--connect", &to_b_tls),
        &dir.join("bridge-a.log"),
    );
    a_lines.wait_for("A's peer", Duration::from_secs(30), peer_connected);
    b_status.wait_for(
        "host A's master, seen on host B",
        Duration::from_secs(30),
        |l| beat(l).is_some_and(|v| v["role"] == "master"),
    );

    // A master stopped before its run started exits non-zero (it says so).
    // SAFETY: kill takes a pid and a signal number only.
    unsafe { libc::kill(master.id() as i32, libc::SIGINT) };
    wait_exit(&mut master, "master", Duration::from_secs(10));
    for (p, what) in [
        (&mut st_a, "status A"),
        (&mut st_b, "status B"),
        (&mut ba, "bridge A"),
        (&mut bb, "bridge B"),
    ] {
        interrupt(p, what);
    }
    h.assert_clean();
}
