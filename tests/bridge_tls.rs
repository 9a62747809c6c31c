//! Mutual TLS between the bridges (see `tests/hosts` for the two hosts).
//! The test makes its own certificates with the openssl CLI: a CA, one
//! certificate per host signed by it, and a rogue certificate signed by
//! another CA. Host B's bridge listens on `tls/`; a master runs on host A
//! and publishes its heartbeats there. Then, from host A:
//! - a peer that trusts our CA (so it can check B) but presents the rogue
//!   certificate cannot connect, and none of host A's samples reach host B;
//! - a peer speaking plain TCP to the TLS port cannot either;
//! - the peer with host A's certificate connects, and the master's
//!   heartbeats do reach host B: what the first two could not carry is
//!   exactly what the path carries once the right peer is on it.

#![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test

mod hosts;
mod runtime_util;
use hosts::*;
use runtime_util::{ns, scratch, set};

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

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

/// A self-signed CA `name`.pem/.key in `dir`.
fn ca(dir: &Path, name: &str) {
    openssl(
        dir,
        &[
            "req",
            "-x509",
            "-newkey",
            "ec",
            "-pkeyopt",
            "ec_paramgen_curve:prime256v1",
            "-nodes",
            "-keyout",
            &format!("{name}.key"),
            "-out",
            &format!("{name}.pem"),
            "-days",
            "2",
            "-subj",
            &format!("/CN={name}"),
            "-addext",
            "basicConstraints=critical,CA:TRUE",
            "-addext",
            "keyUsage=critical,keyCertSign,cRLSign",
        ],
    );
}

/// `name`.pem/.key in `dir`, for `ip`, signed by the CA `by`.
fn leaf(dir: &Path, name: &str, ip: &str, by: &str) {
    let ext = format!("{name}.ext");
    std::fs::write(
        dir.join(&ext),
        format!(
            "basicConstraints=critical,CA:FALSE\nkeyUsage=critical,digitalSignature\n\
             extendedKeyUsage=serverAuth,clientAuth\nsubjectAltName=IP:{ip}\n"
        ),
    )
    .unwrap();
    openssl(
        dir,
        &[
            "req",
            "-newkey",
            "ec",
            "-pkeyopt",
            "ec_paramgen_curve:prime256v1",
            "-nodes",
            "-keyout",
            &format!("{name}.key"),
            "-out",
            &format!("{name}.csr"),
            "-subj",
            &format!("/CN={name}"),
        ],
    );
    openssl(
        dir,
        &[
            "x509",
            "-req",
            "-in",
            &format!("{name}.csr"),
            "-CA",
            &format!("{by}.pem"),
            "-CAkey",
            &format!("{by}.key"),
            "-set_serial",
            "1",
            "-days",
            "2",
            "-extfile",
            &ext,
            "-out",
            &format!("{name}.pem"),
        ],
    );
}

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

fn bridge(cfg: &Path, namespace: &str, flag: &str, endpoint: &str) -> Vec<String> {
    [
        "bridge",
        "--namespace",
        namespace,
        "--config",
        cfg.to_str().unwrap(),
        flag,
        endpoint,
    ]
    .iter()
    .map(|s| s.to_string())
    .collect()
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
    let (mut peer, mut lines) = start_bridge(&h.a, &argv(args), log);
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
    while b_lines.comes(Duration::from_millis(1), |_| false) {}
    while b_status.comes(Duration::from_millis(1), |_| false) {}
    assert!(
        !b_lines.seen.iter().any(|l| l.contains("bridge: peer")),
        "host B's bridge had a peer with {what} on the other end: {:?}",
        b_lines.seen
    );
    assert!(
        !b_status
            .seen
            .iter()
            .any(|l| beat(l).is_some_and(|v| v["role"] == "master")),
        "{what}: host A's master reached host B"
    );
}

#[test]
fn only_a_peer_with_a_certificate_of_the_ca_gets_in_and_nothing_else_crosses() {
    let h = Hosts::new("tls");
    let dir = scratch("tls");
    let tls = dir.join("tls");
    std::fs::create_dir_all(&tls).unwrap();
    ca(&tls, "ca");
    ca(&tls, "rogue-ca");
    leaf(&tls, "host-a", h.a.ip, "ca");
    leaf(&tls, "host-b", h.b.ip, "ca");
    leaf(&tls, "rogue", h.a.ip, "rogue-ca");
    let cfg_a = config(&dir, "a", Some(("ca", "host-a")));
    let cfg_b = config(&dir, "b", Some(("ca", "host-b")));
    // Trusts our CA (so it can check host B), but its own certificate is not ours.
    let cfg_rogue = config(&dir, "rogue", Some(("ca", "rogue")));
    let cfg_plain = config(&dir, "plain", None);
    let namespace = ns("tls");

    let (mut bb, mut b_lines) = start_bridge(
        &h.b,
        &argv(&bridge(
            &cfg_b,
            &namespace,
            "--listen",
            &h.b.endpoint("tls"),
        )),
        &dir.join("bridge-b.log"),
    );
    let said = b_lines.wait_for("B's TLS line", Duration::from_secs(10), |l| {
        l.contains("mutual TLS") || l.contains("unauthenticated")
    });
    assert!(said.contains("bridge: mutual TLS"), "{said}");
    let (mut st_b, mut b_status) = start_status(&h.b, &namespace, &dir.join("status-b.log"));
    let (mut st_a, mut a_status) = start_status(&h.a, &namespace, &dir.join("status-a.log"));
    let res = dir.join("res");
    let mut master = h.a.spawn(
        &[
            "master",
            "--config",
            cfg_a.to_str().unwrap(),
            "--namespace",
            &namespace,
            "--pc",
            "ptdpc",
            "--result-dir",
            res.to_str().unwrap(),
        ],
        &dir.join("master.log"),
    );
    // The master publishes on host A before anyone tries to carry it.
    a_status.wait_for("the master on A", Duration::from_secs(30), |l| {
        beat(l).is_some_and(|v| v["role"] == "master")
    });

    let to_b_tls = h.b.endpoint("tls");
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
    let (mut ba, mut a_lines) = start_bridge(
        &h.a,
        &argv(&bridge(&cfg_a, &namespace, "--connect", &to_b_tls)),
        &dir.join("bridge-a.log"),
    );
    let said = a_lines.wait_for("A's TLS line", Duration::from_secs(10), |l| {
        l.contains("mutual TLS") || l.contains("unauthenticated")
    });
    assert!(said.contains("bridge: mutual TLS"), "{said}");
    a_lines.wait_for("A's peer", Duration::from_secs(30), |l| {
        l.contains("bridge: peer") && l.contains("connected")
    });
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
    for host in [&h.a, &h.b] {
        assert_eq!(
            host.leftovers(),
            Vec::<PathBuf>::new(),
            "host {}",
            host.label
        );
    }
}
