//! A peer that holds a valid certificate but sends garbage. Two emulated
//! hosts (`testkit::hosts`), mutual TLS, master on A, slave on B, no shim;
//! while they run, a third Zenoh peer on host A, with host A's certificate,
//! connects to bridge B and publishes on the key `command/master_to_slave`
//! crosses on (`bridge::frame_key`) at twice the command rate: frames too
//! short, too long and empty, random bytes of the right size, NaN and
//! out-of-range fields, an unknown passivity mode, backwards and replayed
//! `seq`s; the replayed ones carry a bridge's frame stamp
//! (`bridge::frame_stamp`) that skips every other number, as if every other
//! frame of a bridge had been lost on the way. Checked: the frames of a
//! wrong size are rejected and counted by bridge B (`malformed inbound
//! frame(s) rejected`) and reach no port; every other one reaches the
//! slave, which rejects each under its reason (`rx[master_to_slave].rejects`)
//! and accepts every command of the master and nothing else (`telepass
//! account`: none lost in transit, none unexplained); bridge B reports
//! exactly the frames the stamps skipped as lost between the bridges, and
//! nothing else anywhere; no row of the slave is non-finite or beyond the
//! steering envelope; the master, the slave and both bridges exit cleanly.
//!
//! The garbage peer is this test binary again (`garbage_peer`, ignored
//! unless started with its environment), run on host A.

#![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test

use testkit::hosts::*;
use testkit::{csv_rows, ns, scratch};

use bridge::zenoh::{self, Wait};
use iceoryx2::prelude::{MessagingPattern, ipc};
use protocol::{CommandSample, Hop, WirePcMode};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// `NAMESPACE ENDPOINT TLS_DIR PER_CLASS`: set, `garbage_peer` runs.
const PEER_ENV: &str = "TELEPASS_GARBAGE_PEER";
const PER_CLASS: u64 = 250;
/// Far beyond any sequence number of the run: a frame with it fails on its
/// fields, not on its order.
const FUTURE_SEQ: u64 = 1 << 40;
/// Commands still on their way at the stop, at most: 1 kHz times the
/// round of both bridges (≤ 3 ms on this 2-core VM, docs/benchmarks.md).
const IN_FLIGHT_AT_STOP: u64 = 5;
/// The crossing token the replayed frames' stamps claim.
const FORGED_TOKEN: u64 = 0x6a72_6265_6167_6521;

/// The garbage, one class per kind of rejection.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Class {
    Short,
    Long,
    Empty,
    Random,
    Nan,
    OutOfRange,
    BadMode,
    Backwards,
    Replayed,
}

const CLASSES: [Class; 9] = [
    Class::Short,
    Class::Long,
    Class::Empty,
    Class::Random,
    Class::Nan,
    Class::OutOfRange,
    Class::BadMode,
    Class::Backwards,
    Class::Replayed,
];

impl Class {
    fn wrong_size(self) -> bool {
        matches!(self, Class::Short | Class::Long | Class::Empty)
    }
}

/// splitmix64: the random bytes, the same every run.
fn next(state: &mut u64) -> u64 {
    *state = state.wrapping_add(0x9e37_79b9_7f4a_7c15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

fn bytes(s: &CommandSample) -> Vec<u8> {
    let n = std::mem::size_of::<CommandSample>();
    // SAFETY: CommandSample is #[repr(C)] plain data of n bytes.
    unsafe { std::slice::from_raw_parts((s as *const CommandSample).cast::<u8>(), n) }.to_vec()
}

/// A command the validator would accept but for what `class` changes.
fn plausible(seq: u64) -> CommandSample {
    CommandSample {
        seq,
        x_m_rad: 0.1,
        v_m_rad_s: 0.2,
        pc_mode: WirePcMode::from(ptdpc::PcMode::Ptdpc).to_wire(),
        ..Default::default()
    }
}

/// The `i`-th frame of `class` (payload only: the service has no user header).
fn frame(class: Class, i: u64, rng: &mut u64) -> Vec<u8> {
    let n = std::mem::size_of::<CommandSample>();
    let random = |rng: &mut u64, len: usize| -> Vec<u8> {
        (0..len.div_ceil(8))
            .flat_map(|_| next(rng).to_le_bytes())
            .take(len)
            .collect()
    };
    match class {
        Class::Short => random(rng, n - 1 - (i as usize % (n - 1))),
        Class::Long => random(rng, n + 1 + i as usize % 64),
        Class::Empty => Vec::new(),
        Class::Random => random(rng, n),
        Class::Nan => bytes(&CommandSample {
            x_m_rad: f64::NAN,
            ..plausible(FUTURE_SEQ + i)
        }),
        Class::OutOfRange => bytes(&CommandSample {
            x_m_rad: 10.0,
            ..plausible(FUTURE_SEQ + i)
        }),
        Class::BadMode => bytes(&CommandSample {
            pc_mode: 99,
            ..plausible(FUTURE_SEQ + i)
        }),
        // The master is past seq 1000 when the garbage starts.
        Class::Backwards => bytes(&plausible(500 - i % 500)),
        Class::Replayed => bytes(&plausible(7)),
    }
}

/// Why the slave must reject a random frame: the validator's checks in its
/// order (sequence, then x, v, energy, mode), written out independently.
fn random_reason(s: &CommandSample) -> &'static str {
    let field = |v: f64, max: f64| {
        if !v.is_finite() {
            Some("non_finite")
        } else if v.abs() > max {
            Some("out_of_range")
        } else {
            None
        }
    };
    if s.seq <= 100_000 {
        return "seq_backwards";
    }
    field(s.x_m_rad, std::f64::consts::PI)
        .or(field(s.v_m_rad_s, 50.0))
        .or(field(s.energy_in_j, 1e6))
        .unwrap_or(if WirePcMode::from_wire(s.pc_mode).is_some() {
            "accepted"
        } else {
            "bad_mode"
        })
}

/// Every frame the peer sends, in order, with its class.
fn garbage(per_class: u64) -> Vec<(Class, Vec<u8>)> {
    let mut rng = 0x7e1e_9a55_u64;
    (0..per_class)
        .flat_map(|i| CLASSES.map(|c| (c, i)))
        .map(|(c, i)| (c, frame(c, i, &mut rng)))
        .collect()
}

/// The garbage peer (run by the test on host A).
#[test]
#[ignore = "started by a_peer_with_a_valid_certificate_sending_garbage_… on host A"]
fn garbage_peer() {
    let Ok(args) = std::env::var(PEER_ENV) else {
        return;
    };
    let a: Vec<&str> = args.split(' ').collect();
    let (namespace, endpoint, tls, per_class) = (a[0], a[1], Path::new(a[2]), a[3]);
    // The key the bridges carry the command hop on, from the service the
    // master has made on this host.
    let node = protocol::make_node(namespace, "garbage_peer").unwrap();
    let name = protocol::service_name(namespace, Hop::MasterToSlave.service());
    let details = <ipc::Service as iceoryx2::service::Service>::details(
        &name.as_str().try_into().unwrap(),
        node.config(),
        MessagingPattern::PublishSubscribe,
    )
    .unwrap()
    .expect("the master's command service on host A");
    let key = bridge::frame_key(&details.static_details).unwrap();
    let files = bridge::TlsFiles {
        root_ca: tls.join("ca.pem"),
        cert: tls.join("host-a.pem"),
        key: tls.join("host-a.key"),
    };
    let ep = bridge::Endpoint::parse("--connect", endpoint).unwrap();
    let config = bridge::zconfig::build(None, &[], &[ep], Some(&files)).unwrap();
    let session = zenoh::open(config).wait().unwrap();
    // Blocking, not dropping: every frame this peer makes reaches bridge B.
    let publisher = session
        .declare_publisher(key)
        .congestion_control(zenoh::qos::CongestionControl::Block)
        .wait()
        .unwrap();
    // Ready once bridge B's subscriber for the hop is known here.
    let deadline = Instant::now() + Duration::from_secs(30);
    while !publisher.matching_status().wait().unwrap().matching() {
        assert!(Instant::now() < deadline, "no subscriber for the hop");
        std::thread::sleep(Duration::from_millis(5));
    }
    println!("garbage: matched");
    let frames = garbage(per_class.parse().unwrap());
    let t0 = Instant::now();
    for (i, (class, f)) in frames.iter().enumerate() {
        // Pacing, not synchronisation: a frame every 500 µs.
        let due = t0 + Duration::from_micros(500 * i as u64);
        if let Some(d) = due.checked_duration_since(Instant::now()) {
            std::thread::sleep(d);
        }
        let put = publisher.put(f.clone());
        let put = if *class == Class::Replayed {
            // The k-th replay as frame 2k + 1 of a crossing: one gap each.
            let k = (i / CLASSES.len()) as u64;
            put.attachment(&bridge::frame_stamp(FORGED_TOKEN, 2 * k + 1)[..])
        } else {
            put
        };
        put.wait().unwrap();
    }
    println!("garbage: sent {}", frames.len());
    drop(publisher);
    drop(session);
    drop(node);
    let _ = protocol::cleanup_namespace(namespace);
}

/// Frames a bridge said were lost between the bridges, per service.
fn lost_between_bridges(log: &Path) -> std::collections::BTreeMap<String, u64> {
    let mut lost = std::collections::BTreeMap::new();
    for l in std::fs::read_to_string(log).unwrap().lines() {
        let Some((n, rest)) = l
            .strip_prefix("bridge: ")
            .and_then(|l| l.split_once(" frame(s) of "))
        else {
            continue;
        };
        if let Some((service, _)) = rest.split_once(" lost between the bridges") {
            *lost.entry(service.to_string()).or_default() += n.parse::<u64>().unwrap();
        }
    }
    lost
}

/// Malformed frames bridge B said it rejected (`bridge-b.log`).
fn malformed(log: &Path) -> u64 {
    std::fs::read_to_string(log)
        .unwrap()
        .lines()
        .filter_map(|l| {
            l.strip_prefix("bridge: ")?
                .split_once(" malformed inbound frame(s) rejected")?
                .0
                .parse::<u64>()
                .ok()
        })
        .sum()
}

fn config(dir: &Path, name: &str, cert: &str) -> PathBuf {
    let sub = dir.join(name);
    std::fs::create_dir_all(&sub).unwrap();
    let extra = format!(
        "[bridge]\ntls_root_ca = \"../tls/ca.pem\"\ntls_cert = \"../tls/{cert}.pem\"\n\
         tls_key = \"../tls/{cert}.key\"\n"
    );
    bridged_config(&sub, 8.0, "shim = \"none\"", &extra)
}

#[test]
fn a_peer_with_a_valid_certificate_sending_garbage_is_rejected_and_counted() {
    let h = Hosts::new("garb");
    let dir = scratch("garb");
    certificates(&dir.join("tls"), &h);
    let (cfg_a, cfg_b) = (
        config(&dir, "cfg-a", "host-a"),
        config(&dir, "cfg-b", "host-b"),
    );
    let (ca, cb) = (cfg_a.to_str().unwrap(), cfg_b.to_str().unwrap());
    let namespace = ns("garb");
    let to_b = h.b.endpoint("tls");
    let Bridges {
        a: mut ba,
        b: mut bb,
        ..
    } = Bridges::start_each(
        &h,
        &namespace,
        [ca, cb],
        "tls",
        &[],
        &dir,
        Duration::from_secs(30),
    );
    let (mut st, mut watch) = start_status(&h.b, &namespace, &dir.join("status-b.log"));
    let (ra, rb) = (dir.join("a"), dir.join("b"));
    let mut slave = spawn_side(&h.b, "slave", cb, &namespace, &rb, &dir);
    let mut master = spawn_side(&h.a, "master", ca, &namespace, &ra, &dir);
    // The master's heartbeats reach B through the bridges: past seq 1000.
    watch.wait_for("the master past 1 s", Duration::from_secs(60), |l| {
        beat(l).is_some_and(|v| v["role"] == "master" && v["cycle"].as_u64() >= Some(1000))
    });
    let tls = dir.join("tls");
    let env = format!("{namespace} {to_b} {} {PER_CLASS}", tls.display());
    let exe = std::env::current_exe().unwrap();
    let mut peer =
        h.a.command(
            exe.to_str().unwrap(),
            &["garbage_peer", "--exact", "--ignored", "--nocapture"],
        )
        .env(PEER_ENV, env)
        .stdout(std::process::Stdio::piped())
        .stderr(std::fs::File::create(dir.join("peer.log")).unwrap())
        .spawn()
        .unwrap();
    let mut peer_lines = Lines::of(&mut peer);
    peer_lines.wait_for("the garbage sent", Duration::from_secs(60), |l| {
        l.starts_with("garbage: sent")
    });
    assert!(wait_exit(&mut peer, "garbage peer", Duration::from_secs(30)).success());
    let timeout = Duration::from_secs(60);
    assert!(wait_exit(&mut master, "master", timeout).success());
    assert!(wait_exit(&mut slave, "slave", timeout).success());
    interrupt(&mut st, "status B");
    interrupt(&mut ba, "bridge A");
    interrupt(&mut bb, "bridge B");

    // What the slave must have rejected, and why.
    let frames = garbage(PER_CLASS);
    let mut want = std::collections::BTreeMap::<&str, u64>::new();
    for (c, f) in &frames {
        let reason = match c {
            c if c.wrong_size() => "malformed",
            Class::Random => {
                // SAFETY: f holds size_of::<CommandSample>() bytes; read unaligned.
                let s = unsafe { std::ptr::read_unaligned(f.as_ptr().cast::<CommandSample>()) };
                random_reason(&s)
            }
            Class::Nan => "non_finite",
            Class::OutOfRange => "out_of_range",
            Class::BadMode => "bad_mode",
            Class::Backwards | Class::Replayed => "seq_backwards",
            _ => unreachable!(),
        };
        *want.entry(reason).or_default() += 1;
    }
    assert_eq!(
        want.get("accepted"),
        None,
        "a random frame would pass: {want:?}"
    );
    eprintln!("garbage sent, by the reason it must be rejected for: {want:?}");

    // Wrong sizes: rejected and counted by bridge B, never delivered.
    assert_eq!(
        malformed(&dir.join("bridge-b.log")),
        want["malformed"],
        "bridge B's malformed count"
    );
    // The rest: counted by the slave, each under its reason.
    let s = result(&rb, "slave");
    let rx = s["rx"]
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["hop"] == Hop::MasterToSlave.name())
        .unwrap();
    let r = &rx["rejects"];
    for reason in ["non_finite", "out_of_range", "bad_mode"] {
        assert_eq!(
            r[reason].as_u64().unwrap(),
            want.get(reason).copied().unwrap_or(0),
            "{reason}: {rx}"
        );
    }
    // A replay or a step back is a duplicate if it meets the newest command
    // the slave accepted, else behind it.
    assert_eq!(
        r["seq_backwards"].as_u64().unwrap() + r["duplicate"].as_u64().unwrap(),
        want["seq_backwards"],
        "{rx}"
    );
    let right_size = frames.len() as u64 - want["malformed"];
    assert_eq!(rx["rejected"].as_u64().unwrap(), right_size, "{rx}");
    assert_eq!(
        rx["received"].as_u64().unwrap(),
        rx["accepted"].as_u64().unwrap() + right_size,
        "{rx}"
    );
    // Accepted: the master's commands, all but those still on their way
    // when the slave stopped (the two stop at the same planned instant;
    // `telepass account` cannot judge this hop, the garbage's seqs look
    // like phantoms and duplicates of the master's to it). None was lost
    // between the bridges: the master's frames are stamped too, and the
    // only gaps bridge B saw are the forged ones (below).
    let m = result(&ra, "master");
    let sent = m["tx"]
        .as_array()
        .unwrap()
        .iter()
        .find(|t| t["hop"] == Hop::MasterToSlave.name())
        .unwrap()["sent"]
        .as_u64()
        .unwrap();
    let accepted = rx["accepted"].as_u64().unwrap();
    assert!(
        accepted <= sent && sent - accepted <= IN_FLIGHT_AT_STOP,
        "{rx}, master sent {sent}"
    );
    // Lost between the bridges: exactly what the forged stamps skipped.
    let command = protocol::service_name(&namespace, Hop::MasterToSlave.service());
    let want_lost =
        std::collections::BTreeMap::from([(command.as_str().to_string(), PER_CLASS - 1)]);
    assert_eq!(lost_between_bridges(&dir.join("bridge-b.log")), want_lost);
    assert!(lost_between_bridges(&dir.join("bridge-a.log")).is_empty());
    // Nothing reached the actuator: every row finite, every angle inside
    // the validator's envelope.
    let (header, rows) = csv_rows(&rb.join("slave-0.csv"));
    for row in &rows {
        for (name, v) in header.iter().zip(row) {
            assert!(v.is_finite(), "slave row {name} = {v}");
            if name.ends_with("_rad") {
                assert!(v.abs() <= std::f64::consts::PI, "slave row {name} = {v}");
            }
        }
    }
    h.assert_clean();
}
