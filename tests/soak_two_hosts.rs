//! The two-host soak: a bridged deployment on two emulated hosts
//! (`testkit::hosts`: network namespaces joined by a veth pair, mutual TLS
//! between the bridges), master and shim on host A, slave on host B,
//! `rt-config/soak.toml`'s link (jittered delay, burst loss, deliver_all) and
//! rates (commands at 1 kHz), with one one-sided Zenoh lease expiry: bridge
//! B frozen (SIGSTOP) until bridge A has declared its peer gone (4 s lease),
//! then resumed (SIGCONT).
//!
//! Judged afterwards, from what the processes and bridges wrote:
//! - every sample of every hop accounted for by `telepass account`
//!   (invariants held: no unexplained loss, phantom or duplicate; a loss in
//!   transit only on a hop that crosses and only around the freeze);
//! - no inbound frame dropped by either bridge (its once-a-second report);
//! - no frame lost between the bridges before the freeze (the gaps in each
//!   crossing's frame counter, reported per service once a second), no
//!   sample lost in transit outside the freeze, and on each hop no more
//!   reported lost between the bridges than `telepass account` finds lost
//!   in transit (those of the freeze are reported once frames flow again),
//!   and every sample lost in transit said by a bridge: lost between the
//!   bridges (gaps in the frame counter) or in the sending bridge's own
//!   iceoryx2 backlog while the frozen peer held its link (gaps in the
//!   hop's seqs with a full queue behind them, `bridge::backlog`);
//! - each process's resident set at the end within
//!   `supervise::soak::RSS_TOLERANCE_KIB` of its steady-state start (their
//!   final snapshots), and each bridge's (`/proc/PID/status`) from the start
//!   to the freeze and from the recovery to the stop;
//! - the bridges' status true throughout: every heartbeat of either bridge
//!   `ready` from the start until the freeze and from the recovery until the
//!   processes stop, none of bridge A `ready` while its peer is gone, none of
//!   bridge B `ready` after the resume before it has its peer again; the
//!   stdout lines say the peer went (A, after the lease; B, on its resume,
//!   that it was stalled longer than the lease) and came back (both), and
//!   both exit cleanly on SIGINT.
//!
//! The test runs it for 24 s. The soak of docs/deploying.md is the same
//! test for longer: `TELEPASS_TWO_HOST_SOAK=10m cargo test --release --test
//! soak_two_hosts -- --nocapture`, with `TELEPASS_TWO_HOST_SOAK_OUT=FILE` to
//! keep the summary (JSON) it prints.

#![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test

use testkit::hosts::*;
use testkit::{now_ns, ns, preset, scratch, set};

use std::path::{Path, PathBuf};
use std::time::Duration;

/// The soak's length (`supervise::parse_duration_s`: `600`, `10m`, ...).
const DURATION_ENV: &str = "TELEPASS_TWO_HOST_SOAK";
/// Where to write the summary (JSON), if anywhere.
const OUT_ENV: &str = "TELEPASS_TWO_HOST_SOAK_OUT";
const SHORT_S: f64 = 24.0;

/// rt-config/soak.toml for `duration_s`, the shim with the master, bridged,
/// with `cert`'s mutual-TLS files (in `../tls`), written as `dir/NAME.toml`.
fn soak_config(dir: &Path, name: &str, duration_s: f64, cert: &str) -> PathBuf {
    let text = std::fs::read_to_string(preset("soak")).unwrap();
    let text = set(&text, "experiment", "duration_s", &duration_s.to_string());
    // As rt-config/rt-box.toml, the two-host preset: after a lease expiry
    // the link can deliver one sample and stall again.
    let text = set(&text, "runtime", "recovery_samples", "2");
    let text = format!(
        "{text}\n[deploy]\nshim = \"with_master\"\nbridged = true\n\n[bridge]\n\
         tls_root_ca = \"tls/ca.pem\"\ntls_cert = \"tls/{cert}.pem\"\ntls_key = \"tls/{cert}.key\"\n"
    );
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(&path, text).unwrap();
    path
}

/// VmRSS of `pid`, KiB.
fn rss_kib(pid: u32) -> u64 {
    let s = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap();
    s.lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.split_whitespace().next()?.parse().ok())
        .unwrap_or_else(|| panic!("no VmRSS for {pid}"))
}

/// The bridge heartbeats of `pid` among `lines`: (t_ns, ready).
fn bridge_beats(lines: &[String], pid: u32) -> Vec<(u64, bool)> {
    lines
        .iter()
        .filter_map(|l| beat(l))
        .filter(|v| v["role"] == "bridge" && v["pid"].as_u64() == Some(u64::from(pid)))
        .map(|v| (v["t_ns"].as_u64().unwrap(), v["state"] == "ready"))
        .collect()
}

/// Waits for `role`'s heartbeat in `state` stamped after `after_ns`; its stamp.
fn state_after(lines: &mut Lines, role: &str, state: &str, after_ns: u64, within: Duration) -> u64 {
    let l = lines.wait_for(&format!("{role} {state}"), within, |l| {
        beat(l).is_some_and(|v| {
            v["role"] == role && v["state"] == state && v["t_ns"].as_u64() > Some(after_ns)
        })
    });
    beat(&l).unwrap()["t_ns"].as_u64().unwrap()
}

#[test]
fn two_host_soak_accounts_every_sample_through_a_one_sided_lease_expiry() {
    let duration_s = std::env::var(DURATION_ENV)
        .map(|d| supervise::parse_duration_s(&d).unwrap())
        .unwrap_or(SHORT_S);
    let h = Hosts::new("soak2");
    let dir = scratch("soak2");
    certificates(&dir.join("tls"), &h);
    let cfg_a = soak_config(&dir, "host-a", duration_s, "host-a");
    let cfg_b = soak_config(&dir, "host-b", duration_s, "host-b");
    let (ca, cb) = (cfg_a.to_str().unwrap(), cfg_b.to_str().unwrap());
    let namespace = ns("soak2");
    let Bridges {
        a: mut ba,
        b: mut bb,
        mut a_lines,
        mut b_lines,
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
    // Taken in, so that "B: peer again" below is a line after the resume.
    b_lines.wait_for("B's peer", Duration::from_secs(30), peer_connected);
    let (mut st_a, mut watch_a) = start_status(&h.a, &namespace, &dir.join("status-a.log"));
    let (mut st_b, mut watch_b) = start_status(&h.b, &namespace, &dir.join("status-b.log"));
    let (ra, rb) = (dir.join("a"), dir.join("b"));
    let mut shim = spawn_side(&h.a, "shim", ca, &namespace, &ra, &dir);
    let mut slave = spawn_side(&h.b, "slave", cb, &namespace, &rb, &dir);
    let mut master = spawn_side(&h.a, "master", ca, &namespace, &ra, &dir);
    let long = Duration::from_secs_f64(duration_s + 60.0);
    // Warm: the bridges' resident sets from here.
    let warm_ns = state_after(
        &mut watch_a,
        "master",
        "running",
        0,
        Duration::from_secs(60),
    );
    let fault_cycles = (duration_s / 3.0 * 1000.0) as u64;
    watch_a.wait_for("the master at a third of the run", long, |l| {
        beat(l).is_some_and(|v| {
            v["role"] == "master" && v["cycle"].as_u64() >= Some(fault_cycles.min(2000))
        })
    });
    let bridge_rss_start = [rss_kib(ba.id()), rss_kib(bb.id())];
    watch_a.wait_for("the master at a third of the run", long, |l| {
        beat(l).is_some_and(|v| v["role"] == "master" && v["cycle"].as_u64() >= Some(fault_cycles))
    });

    // One-sided lease expiry: B frozen until A has given up on it.
    let bridge_rss_frozen = [rss_kib(ba.id()), rss_kib(bb.id())];
    let stop_ns = now_ns();
    let a_seen_at_freeze = a_lines.catch_up().len();
    signal(&bb, libc::SIGSTOP);
    a_lines.wait_for("A: peer gone", Duration::from_secs(30), |l| {
        l.contains("bridge: peer") && l.contains(" gone")
    });
    let gone_ns = now_ns();
    // Up to the freeze nothing went missing (a gap the freeze makes shows
    // only once frames flow again).
    for (who, log) in ["A", "B"].iter().zip(bridge_logs(&dir)) {
        let lost = lost_between_bridges(&log);
        assert!(lost.is_empty(), "bridge {who} before the freeze: {lost:?}");
    }
    // Not ready from then on: said with the going, or before it (a
    // discovery the missing peer's traffic set off can flip it first).
    let said_since_freeze = a_lines.seen[a_seen_at_freeze..]
        .iter()
        .rposition(|l| l.contains("bridge: not ready") || l.contains("bridge: ready"))
        .map(|i| a_lines.seen[a_seen_at_freeze + i].contains("bridge: not ready"));
    if said_since_freeze != Some(true) {
        a_lines.wait_for("A: not ready", Duration::from_secs(5), |l| {
            l.contains("bridge: not ready")
        });
    }
    let cont_ns = now_ns();
    signal(&bb, libc::SIGCONT);
    // B knows it was gone longer than the lease, and says its peer went.
    b_lines.wait_for("B: stalled", Duration::from_secs(30), |l| {
        l.starts_with("bridge: stalled for")
    });
    b_lines.wait_for("B: peer gone", Duration::from_secs(5), |l| {
        l.contains("bridge: peer") && l.contains(" gone")
    });
    b_lines.wait_for("B: peer again", Duration::from_secs(30), peer_connected);
    let b_back_ns = now_ns();
    a_lines.wait_for("A: peer again", Duration::from_secs(30), peer_connected);
    let a_back_ns = now_ns();
    // Recovered: each bridge carries again what it dropped while its peer
    // was gone (the peer's mirrors), then says it is ready.
    for (lines, who) in [(&mut a_lines, "A"), (&mut b_lines, "B")] {
        let gone = lines
            .seen
            .iter()
            .rposition(|l| l.contains(" gone ("))
            .unwrap_or(0);
        let dropped = std::cell::RefCell::new(std::collections::BTreeSet::new());
        for l in &lines.seen[gone..] {
            if let Some(s) = l.strip_prefix("bridge: no longer carrying ") {
                dropped.borrow_mut().insert(s.to_string());
            } else if let Some(s) = l.strip_prefix("bridge: carrying ") {
                dropped.borrow_mut().remove(s);
            }
        }
        lines.wait_for(
            &format!("{who} carrying again and ready"),
            Duration::from_secs(30),
            |l| {
                let mut d = dropped.borrow_mut();
                if let Some(s) = l.strip_prefix("bridge: no longer carrying ") {
                    d.insert(s.to_string());
                } else if let Some(s) = l.strip_prefix("bridge: carrying ") {
                    d.remove(s);
                }
                d.is_empty() && l.contains("bridge: ready")
            },
        );
    }
    // ... and stays so: both bridges' heartbeats `ready` for a second on end
    // (a discovery settling after the reconnection flips them meanwhile).
    let stable_since = std::cell::RefCell::new([None::<u64>; 2]);
    watch_a.wait_for("both bridges ready for 1 s", Duration::from_secs(30), |l| {
        let Some(v) = beat(l).filter(|v| v["role"] == "bridge") else {
            return false;
        };
        let pid = v["pid"].as_u64();
        let i = if pid == Some(u64::from(ba.id())) {
            0
        } else {
            1
        };
        let t = v["t_ns"].as_u64().unwrap();
        let mut st = stable_since.borrow_mut();
        st[i] = if v["state"] == "ready" && t > cont_ns {
            Some(st[i].unwrap_or(t))
        } else {
            None
        };
        st.iter().all(|s| s.is_some_and(|s| t >= s + 1_000_000_000))
    });
    let ready_again_ns = stable_since
        .borrow()
        .iter()
        .flatten()
        .copied()
        .max()
        .unwrap();
    let seen_up = [
        state_after(
            &mut watch_a,
            "master",
            "running",
            cont_ns,
            Duration::from_secs(30),
        ),
        state_after(
            &mut watch_b,
            "slave",
            "running",
            cont_ns,
            Duration::from_secs(30),
        ),
    ];
    let recovered_ns = seen_up[0].max(seen_up[1]).max(ready_again_ns);
    // The reconnection allocates a new transport (Zenoh's buffers, TLS
    // state) and the allocator keeps what the old one freed: the resident
    // set is judged flat on each side of the freeze, not across it.
    let bridge_rss_recovered = [rss_kib(ba.id()), rss_kib(bb.id())];

    for (p, what) in [
        (&mut master, "master"),
        (&mut slave, "slave"),
        (&mut shim, "shim"),
    ] {
        assert!(wait_exit(p, what, long).success(), "{what}");
    }
    let bridge_rss_end = [rss_kib(ba.id()), rss_kib(bb.id())];
    interrupt(&mut st_a, "status A");
    interrupt(&mut st_b, "status B");
    interrupt(&mut ba, "bridge A");
    interrupt(&mut bb, "bridge B");
    let (beats_a, beats_b) = (watch_a.rest(), watch_b.rest());
    let (out_a, out_b) = (a_lines.rest(), b_lines.rest());

    // The run's timeline.
    let start_at_ns = result(&ra, "master")["start_at_ns"].as_u64().unwrap();
    let stop_at_ns = start_at_ns + (duration_s * 1e9) as u64;
    let rel = |t: u64| (t as f64 - start_at_ns as f64) * 1e-9;

    // Status: true throughout.
    let (pid_a, pid_b) = (ba.id(), bb.id());
    let settle_ns = 300_000_000; // a beat every 100 ms, ready 200 ms after a change
    let mut observed = serde_json::Map::new();
    for (name, pid, beats) in [("a", pid_a, &beats_a), ("b", pid_b, &beats_b)] {
        let all = bridge_beats(beats, pid);
        let steady = |t: u64| {
            (start_at_ns..stop_ns).contains(&t)
                || (recovered_ns..stop_at_ns.saturating_sub(500_000_000)).contains(&t)
        };
        let n_steady = all.iter().filter(|(t, _)| steady(*t)).count();
        let not_ready: Vec<f64> = all
            .iter()
            .filter(|(t, r)| steady(*t) && !r)
            .map(|(t, _)| rel(*t))
            .collect();
        assert!(
            not_ready.is_empty(),
            "bridge {name} not ready in steady state at {not_ready:?} s (freeze {:.3}..{:.3} s, \
             recovered {:.3} s)",
            rel(stop_ns),
            rel(cont_ns),
            rel(recovered_ns)
        );
        // A beat every 100 ms over the steady spans, give or take a late one.
        let span_s = (stop_ns - start_at_ns) as f64 * 1e-9
            + (stop_at_ns.saturating_sub(500_000_000 + recovered_ns)) as f64 * 1e-9;
        assert!(
            n_steady as f64 >= span_s * 8.0,
            "bridge {name}: {n_steady} beats in {span_s:.1} s of steady state"
        );
        observed.insert(format!("bridge_{name}_steady_beats_ready"), n_steady.into());
    }
    let a_all = bridge_beats(&beats_a, pid_a);
    let lying_a: Vec<f64> = a_all
        .iter()
        .filter(|(t, r)| *r && (gone_ns + settle_ns..cont_ns).contains(t))
        .map(|(t, _)| rel(*t))
        .collect();
    assert!(
        lying_a.is_empty(),
        "bridge A ready without its peer at {lying_a:?} s"
    );
    let b_all = bridge_beats(&beats_b, pid_b);
    let lying_b: Vec<f64> = b_all
        .iter()
        .filter(|(t, r)| *r && (cont_ns..b_back_ns).contains(t))
        .map(|(t, _)| rel(*t))
        .collect();
    assert!(
        lying_b.is_empty(),
        "bridge B ready after the resume before it had its peer again, at {lying_b:?} s"
    );
    for (who, out) in [("A", &out_a), ("B", &out_b)] {
        assert!(
            out.iter().all(|l| !l.contains("type error")),
            "bridge {who}: {out:?}"
        );
        assert!(
            out.iter()
                .any(|l| l.starts_with("bridge: stopping on signal")),
            "bridge {who} did not say it stopped: {out:?}"
        );
    }
    // "no peer connected (…; N s so far)" counts from the peer's going.
    let alone_s = (a_back_ns - gone_ns) as f64 * 1e-9 + 1.5;
    for l in &out_a {
        if let Some(n) = l
            .strip_prefix("bridge: no peer connected (")
            .and_then(|r| r.rsplit_once("; ")?.1.strip_suffix(" s so far)"))
        {
            let n: f64 = n.parse().unwrap();
            assert!(
                n <= alone_s,
                "bridge A: {l:?}, alone for at most {alone_s:.1} s"
            );
        }
    }
    let lease_s = (gone_ns - stop_ns) as f64 * 1e-9;
    assert!(
        (3.0..12.0).contains(&lease_s),
        "A gave up on B {lease_s:.3} s after the freeze (lease 4 s)"
    );

    // Every sample accounted for, per hop.
    let v = account(&cfg_a, &[&ra, &rb]);
    assert_eq!(v["invariants_held"], true, "{v:#}");
    let window = (
        rel(stop_ns) - 1.0 - 0.25, // command timeout and the link's longest delay
        rel(recovered_ns),
    );
    let mut hops = serde_json::Map::new();
    let (mut lost_outside, mut outside_at) = (0, Vec::new());
    for name in [
        "master_to_shim",
        "shim_to_slave",
        "slave_to_shim",
        "shim_to_master",
    ] {
        let hv = hop(&v, name);
        let a = &hv["account"];
        for k in ["unexplained_loss", "phantom", "duplicates"] {
            assert_eq!(a[k], 0, "{name}: {k}: {hv}");
        }
        assert!(a["sent"].as_u64().unwrap() > 0, "{name}: {a}");
        let lost = hv["lost_in_transit"].as_u64().unwrap();
        if hv["crosses_bridge"] != true {
            assert_eq!(lost, 0, "{name} does not cross: {hv}");
        }
        let mut outside = 0;
        let seqs = hv["lost_seqs"].as_array().unwrap();
        for (r, q) in hv["lost_sent_s"].as_array().unwrap().iter().zip(seqs) {
            let (from, to) = (r[0].as_f64().unwrap(), r[1].as_f64().unwrap());
            if !(from >= window.0 && to <= window.1) {
                outside += q[1].as_u64().unwrap() - q[0].as_u64().unwrap() + 1;
                if outside_at.len() < 20 {
                    outside_at.push(format!("{name}: lost {from:.3}..{to:.3} s"));
                }
            }
        }
        lost_outside += outside;
        hops.insert(
            name.into(),
            serde_json::json!({
                "crosses_bridge": hv["crosses_bridge"],
                "sent": a["sent"],
                "delivered": a["delivered"],
                "dropped_by_model": a["dropped_by_model"],
                "dropped_by_policy": a["dropped_by_policy"],
                "in_flight_at_stop": a["in_flight_at_stop"],
                "lost_in_transit": lost,
                "lost_in_transit_outside_freeze": outside,
                "unexplained_loss": a["unexplained_loss"],
                "phantom": a["phantom"],
                "duplicates": a["duplicates"],
                "reordered": a["reordered"],
                "rejected_by_receiver": a["rejected_by_receiver"],
            }),
        );
    }
    let inbox_drops = reported_drops(&dir);
    let logs = bridge_logs(&dir);
    let reported: Vec<(String, u64)> = logs.iter().flat_map(|l| lost_between_bridges(l)).collect();
    let backlog: Vec<(String, Vec<[u64; 2]>)> =
        logs.iter().flat_map(|l| lost_in_backlog(l)).collect();
    for (name, h) in hops.iter_mut() {
        let hop = protocol::Hop::ALL
            .into_iter()
            .find(|x| x.name() == name)
            .unwrap();
        let of_hop = |s: &str| s.ends_with(&format!("/{}", hop.service()));
        let said: u64 = reported
            .iter()
            .filter(|(s, _)| of_hop(s))
            .map(|(_, n)| n)
            .sum();
        let lost = h["lost_in_transit"].as_u64().unwrap();
        // The bridges never claim more than was lost between them.
        assert!(
            said <= lost,
            "{name}: the bridges reported {said} frame(s) lost between them, only {lost} were"
        );
        // The rest was lost before the sending bridge stamped it: its own
        // iceoryx2 subscriber overflowed while a send waited on the frozen
        // peer (iceoryx2 0.10 does not report it; the bridge finds it from
        // the hop's seqs, `bridge::backlog`). Its ranges may hold seqs the
        // publisher never sent: only the published and lost count.
        let lost_seqs: Vec<[u64; 2]> = lost_seqs(&v, name);
        let said_ranges: Vec<[u64; 2]> = backlog
            .iter()
            .filter(|(s, _)| of_hop(s))
            .flat_map(|(_, r)| r.iter().copied())
            .collect();
        let in_backlog = overlap(&lost_seqs, &said_ranges);
        h["lost_reported_by_bridges"] = said.into();
        h["lost_in_sending_backlog"] = in_backlog.into();
        h["lost_not_reported_by_bridges"] = lost.saturating_sub(said + in_backlog).into();
        assert_eq!(
            said + in_backlog,
            lost,
            "{name}: {lost} lost in transit, {said} reported between the bridges and {in_backlog} \
             in a sending bridge's backlog ({said_ranges:?}); lost: {lost_seqs:?}"
        );
    }

    // Resident sets flat.
    let tol = supervise::soak::RSS_TOLERANCE_KIB;
    let mut rss = serde_json::Map::new();
    for (d, role) in [(&ra, "master"), (&ra, "shim"), (&rb, "slave")] {
        let p = d.join(format!("{role}-snapshot.json"));
        let s: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&p).unwrap()).unwrap();
        let (start, end) = (
            s["rss_kib_start"].as_u64().unwrap(),
            s["rss_kib"].as_u64().unwrap(),
        );
        assert!(end <= start + tol, "{role}: RSS {start} -> {end} KiB");
        rss.insert(
            role.into(),
            serde_json::json!([start, end, s["rss_kib_max"]]),
        );
    }
    for (i, name) in ["bridge_a", "bridge_b"].iter().enumerate() {
        let (start, frozen) = (bridge_rss_start[i], bridge_rss_frozen[i]);
        let (recovered, end) = (bridge_rss_recovered[i], bridge_rss_end[i]);
        assert!(
            frozen <= start + tol && end <= recovered + tol,
            "{name}: RSS {start} -> {frozen} KiB before the freeze, {recovered} -> {end} after"
        );
        rss.insert(
            (*name).into(),
            serde_json::json!([start, frozen, recovered, end]),
        );
    }
    let m = result(&ra, "master");
    let summary = serde_json::json!({
        "duration_s": duration_s,
        "master_cycles": m["loop_timing"]["cycles"],
        "master_missed_deadlines": m["loop_timing"]["missed_deadlines"],
        "warm_at_s": rel(warm_ns),
        "freeze_s": [rel(stop_ns), rel(cont_ns)],
        "a_saw_peer_gone_after_s": lease_s,
        "b_had_peer_again_s_after_resume": (b_back_ns - cont_ns) as f64 * 1e-9,
        "bridges_ready_for_good_s_after_resume": (ready_again_ns - cont_ns) as f64 * 1e-9,
        "recovered_s": rel(recovered_ns),
        "hops": hops,
        "inbox_drops": inbox_drops,
        "rss_kib_start_end_max": rss,
        "status": observed,
        "invariants_held": v["invariants_held"],
    });
    let text = serde_json::to_string_pretty(&summary).unwrap();
    eprintln!("two-host soak:\n{text}");
    if let Ok(p) = std::env::var(OUT_ENV) {
        std::fs::write(&p, &text).unwrap();
    }
    assert_eq!(
        lost_outside, 0,
        "lost in transit outside the freeze {:.3}..{:.3} s: {outside_at:?}",
        window.0, window.1
    );
    assert_eq!(inbox_drops, 0, "the bridges dropped inbound frames");
    h.assert_clean();
}
