//! Master on host A, slave on host B, each host its own network namespace
//! with its own shared memory, joined by a veth pair; the only way across is
//! `telepass bridge` on each host. Checked: the start handshake crosses (the
//! master issues it, host B's processes run on another clock id, so they
//! place it on their own clock), both loops run at their rates, every
//! sample is accounted for per hop, and the master measures the round trip
//! through the bridges. With the shim on host A, the link model's delay is
//! in that round trip.

#![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test

use testkit::hosts::*;
use testkit::{Scratch, ns, scratch};

use std::path::PathBuf;
use std::process::Child;
use std::time::Duration;

/// One bridged deployment across the hosts: `rt-config/deterministic.toml`
/// for `duration_s` with `[deploy] deploy`, both bridges connected, a status
/// watcher on host A, the sides' results in `dir/a` and `dir/b`.
struct Deployment {
    h: Hosts,
    dir: Scratch,
    config: PathBuf,
    namespace: String,
    bridges: Bridges,
    status: Child,
    beats: Lines,
    ra: PathBuf,
    rb: PathBuf,
    duration_s: f64,
}

impl Deployment {
    fn start(h: Hosts, name: &str, duration_s: f64, deploy: &str) -> Self {
        let dir = scratch(name);
        let config = bridged_config(&dir, duration_s, deploy, "");
        let namespace = ns(name);
        let cfg = config.to_str().unwrap();
        let bridges = Bridges::start(&h, &namespace, cfg, &[], &dir, Duration::from_secs(30));
        let (status, beats) = start_status(&h.a, &namespace, &dir.join("status-a.log"));
        let (ra, rb) = (dir.join("a"), dir.join("b"));
        Self {
            h,
            dir,
            config,
            namespace,
            bridges,
            status,
            beats,
            ra,
            rb,
            duration_s,
        }
    }

    /// `role` on host A (`on_a`) or B.
    fn side(&self, role: &str, on_a: bool) -> Child {
        let (host, results) = if on_a {
            (&self.h.a, &self.ra)
        } else {
            (&self.h.b, &self.rb)
        };
        let cfg = self.config.to_str().unwrap();
        spawn_side(host, role, cfg, &self.namespace, results, &self.dir)
    }

    /// Each side done and successful, then the bridges and the watcher
    /// stopped.
    fn finish(&mut self, sides: &mut [(Child, &str)]) {
        let timeout = Duration::from_secs_f64(self.duration_s + 30.0);
        for (p, what) in sides.iter_mut() {
            assert!(wait_exit(p, what, timeout).success(), "{what}");
        }
        interrupt(&mut self.status, "status watcher");
        self.bridges.interrupt();
    }
}

#[test]
fn master_and_slave_on_two_hosts_without_a_shim() {
    let mut h = Hosts::new("two");
    // Host B's processes take the start as issued on another clock.
    h.b.env.push(("TELEPASS_CLOCK_ID".into(), "host-b".into()));
    let duration_s = 5.0;
    let mut d = Deployment::start(h, "two", duration_s, "shim = \"none\"");
    let slave = d.side("slave", false);
    let master = d.side("master", true);
    // The slave's heartbeats reach host A only through the bridges.
    d.beats.wait_for(
        "the slave running, seen on A",
        Duration::from_secs(30),
        |l| is_beat(l, "slave", &["running"]),
    );
    d.finish(&mut [(master, "master"), (slave, "slave")]);
    let (dir, config, ra, rb) = (&d.dir, &d.config, &d.ra, &d.rb);
    let slave_log = std::fs::read_to_string(dir.join("slave.log")).unwrap();
    assert!(
        slave_log.contains("issued on another host's clock"),
        "{slave_log}"
    );

    let (m, s) = (result(ra, "master"), result(rb, "slave"));
    // Rates: every deadline of the run is a cycle or a missed deadline.
    for (r, hz) in [(&m, 1000.0), (&s, 5.0)] {
        let t = &r["loop_timing"];
        let grid = t["cycles"].as_u64().unwrap() + t["missed_deadlines"].as_u64().unwrap();
        let want = duration_s * hz;
        assert!(
            (grid as f64 - want).abs() <= want * 0.01 + 2.0,
            "{}: {grid} of {want} deadlines",
            r["role"]
        );
    }
    // Every sample accounted for, per hop; nothing lost with the link up.
    let v = account(config, &[ra, rb]);
    assert_eq!(v["invariants_held"], true, "{v:#}");
    for (name, min_sent) in [("master_to_slave", 3000), ("slave_to_master", 15)] {
        let hop = hop(&v, name);
        let a = &hop["account"];
        assert_eq!(hop["crosses_bridge"], true);
        assert!(a["sent"].as_u64().unwrap() >= min_sent, "{name}: {a}");
        assert_eq!(a["sent"], a["delivered"], "{name}: {a}");
        assert_eq!(hop["lost_in_transit"], 0, "{name}: {hop}");
        assert_eq!(a["duplicates"], 0);
        assert_eq!(a["reordered"], 0);
    }
    // The master's round trip, on its own clock, through both bridges: a
    // slave step (the echo waits at most one slave poll) plus two crossings.
    let rt = &m["round_trip"]["percentiles_us"];
    let count = rt["count"].as_u64().unwrap();
    let (p50, max) = (rt["p50"].as_f64().unwrap(), rt["max"].as_f64().unwrap());
    assert!(count as f64 >= duration_s * 5.0 - 3.0, "{rt}");
    assert!(p50 > 0.0 && p50 < 50_000.0, "round trip p50 {p50} µs");
    eprintln!("two hosts, no shim: round trip p50 {p50:.0} µs, max {max:.0} µs over {count}");
    d.h.assert_clean();
}

#[test]
fn the_shim_on_the_master_host_delays_the_bridged_hops() {
    let mut d = Deployment::start(Hosts::new("shimA"), "shimA", 4.0, "shim = \"with_master\"");
    let shim = d.side("shim", true);
    let slave = d.side("slave", false);
    let master = d.side("master", true);
    d.finish(&mut [(master, "master"), (slave, "slave"), (shim, "shim")]);
    let (config, ra, rb) = (&d.config, &d.ra, &d.rb);

    let v = account(config, &[ra, rb]);
    assert_eq!(v["invariants_held"], true, "{v:#}");
    for (name, crosses) in [
        ("master_to_shim", false),
        ("shim_to_slave", true),
        ("slave_to_shim", true),
        ("shim_to_master", false),
    ] {
        let hop = hop(&v, name);
        assert_eq!(hop["crosses_bridge"], crosses, "{name}");
        let a = &hop["account"];
        assert!(a["sent"].as_u64().unwrap() > 0, "{name}: {a}");
        assert_eq!(a["sent"], a["delivered"], "{name}: {a}");
    }
    // deterministic.toml: 0.1 s each way in the shim, then the bridge.
    let m = result(ra, "master");
    let p50 = m["round_trip"]["percentiles_us"]["p50"].as_f64().unwrap();
    assert!(
        (200_000.0..260_000.0).contains(&p50),
        "round trip p50 {p50} µs, expected 0.2 s of link delay plus the crossings"
    );
    eprintln!("two hosts, shim on A: round trip p50 {p50:.0} µs");
    d.h.assert_clean();
}

/// The sending bridge held off the CPU (SIGSTOP for 1.5 s, inside the
/// link's lease) while the shim on host A publishes its 1 kHz commands: the
/// bridge's own iceoryx2 subscriber (512 samples) overflows, which iceoryx2
/// does not report. Every sample `telepass account` finds lost in transit
/// is then said by a bridge: in the sending bridge's backlog (its seq gap
/// with a full queue behind it) or between the bridges, none unsaid.
#[test]
fn a_held_sending_bridge_says_what_its_backlog_lost() {
    let mut d = Deployment::start(Hosts::new("heldA"), "heldA", 6.0, "shim = \"with_master\"");
    let shim = d.side("shim", true);
    let slave = d.side("slave", false);
    let master = d.side("master", true);
    d.beats
        .wait_for("the master at 1500 cycles", Duration::from_secs(60), |l| {
            beat(l).is_some_and(|v| v["role"] == "master" && v["cycle"].as_u64() >= Some(1500))
        });
    signal(&d.bridges.a, libc::SIGSTOP);
    // The fault's length, not a synchronisation: three queues' worth.
    std::thread::sleep(Duration::from_millis(1500));
    signal(&d.bridges.a, libc::SIGCONT);
    d.finish(&mut [(master, "master"), (slave, "slave"), (shim, "shim")]);
    let (config, ra, rb) = (&d.config, &d.ra, &d.rb);

    let v = account(config, &[ra, rb]);
    assert_eq!(v["invariants_held"], true, "{v:#}");
    let hv = hop(&v, "shim_to_slave");
    let lost = hv["lost_in_transit"].as_u64().unwrap();
    let logs = bridge_logs(&d.dir);
    let between: u64 = logs
        .iter()
        .flat_map(|l| lost_between_bridges(l))
        .filter(|(s, _)| s.ends_with("/shim_to_slave"))
        .map(|(_, n)| n)
        .sum();
    let said: Vec<[u64; 2]> = logs
        .iter()
        .flat_map(|l| lost_in_backlog(l))
        .filter(|(s, _)| s.ends_with("/shim_to_slave"))
        .flat_map(|(_, r)| r)
        .collect();
    let lost_seqs = lost_seqs(&v, "shim_to_slave");
    let in_backlog = overlap(&lost_seqs, &said);
    eprintln!(
        "held bridge A 1.5 s: shim_to_slave lost {lost} in transit, {in_backlog} said in A's \
         backlog ({said:?}), {between} between the bridges"
    );
    // 1.5 s of 1 kHz commands against a queue of 512.
    assert!(
        in_backlog >= 500,
        "{in_backlog} in the backlog: {said:?}, lost {lost_seqs:?}"
    );
    assert_eq!(
        in_backlog + between,
        lost,
        "lost {lost_seqs:?}, said {said:?}"
    );
    d.h.assert_clean();
}
