//! `telepass soak` through the real binary: a short soak over the lossy,
//! jittered soak preset holds every invariant (and wrote its partial summary
//! while running), and a soak whose slave is killed fails with a non-zero
//! exit status.

#![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test

use testkit::*;

use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

const SOAK_TOML: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/rt-config/soak.toml");

fn soak(out: &Path, namespace: &str, duration: &str, interval: &str) -> Child {
    Command::new(bin())
        .args(["soak", "--config", SOAK_TOML, "--duration", duration])
        .args(["--interval", interval, "--namespace", namespace])
        .arg("--out")
        .arg(out)
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .unwrap()
}

fn read_json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// Polls (bounded) until a partial summary shows the master running.
fn first_partial(out: &Path, child: &mut Child, timeout: Duration) -> serde_json::Value {
    let path = out.join("soak.json");
    let began = Instant::now();
    loop {
        // Written by rename: it exists whole or not at all.
        if let Ok(text) = std::fs::read_to_string(&path) {
            let v: serde_json::Value = serde_json::from_str(&text).unwrap();
            if v["cycles"]["master"].as_u64().is_some_and(|c| c > 0) {
                return v;
            }
        }
        assert!(
            child.try_wait().unwrap().is_none(),
            "soak ended before writing a partial soak.json"
        );
        assert!(began.elapsed() < timeout, "no partial soak.json");
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// The `ROLE_wakeup_latency` intervals of an `.hlog`, judged by their own
/// stamps (start and length, s since the writer started): taken back to
/// back (each starts where the one before ended), the i-th ending no
/// earlier than i × `every_s` (the writer takes one every so many of its
/// stats ticks, and a late tick delays the next, never advances it), at
/// least one taken while the loop ran besides the last, and together
/// reaching past the run's `duration_s` (the writer starts before the loop
/// and takes the last interval after it). How late the writer took each is
/// the scheduler's, not judged.
fn check_intervals(path: &Path, role: &str, every_s: f64, duration_s: f64) {
    let text = std::fs::read_to_string(path).unwrap();
    let tag = format!("Tag={role}_wakeup_latency,");
    let spans: Vec<(f64, f64)> = text
        .lines()
        .filter_map(|l| l.strip_prefix(&tag))
        .map(|l| {
            let f: Vec<f64> = l.split(',').take(2).map(|x| x.parse().unwrap()).collect();
            (f[0], f[1])
        })
        .collect();
    // Stamps are written to the millisecond.
    let ms = 1.5e-3;
    assert!(spans.len() >= 2, "{role}: intervals {spans:?}");
    assert!(
        spans
            .windows(2)
            .all(|w| (w[1].0 - (w[0].0 + w[0].1)).abs() <= ms),
        "{role}: intervals not back to back: {spans:?}"
    );
    let early = spans[..spans.len() - 1]
        .iter()
        .enumerate()
        .find(|(i, (start, len))| start + len < (*i as f64 + 1.0) * every_s - ms);
    assert!(
        early.is_none(),
        "{role}: interval {early:?} ends before its {every_s} s boundary: {spans:?}"
    );
    let (start, len) = spans[spans.len() - 1];
    assert!(
        start + len >= duration_s - ms,
        "{role}: intervals end at {} s, before the {duration_s} s run did: {spans:?}",
        start + len
    );
}

#[test]
fn short_soak_holds_every_invariant() {
    let out = scratch("soak_short");
    let mut child = soak(&out, &ns("soak"), "45s", "5s");
    let partial = first_partial(&out, &mut child, Duration::from_secs(40));
    assert_eq!(partial["complete"], false, "{partial}");
    assert!(
        partial["hops"]["master_to_shim"]["sent"].is_u64(),
        "{partial}"
    );
    // The processes' own live files exist while they run.
    assert!(out.join("processes/master-snapshot.json").exists());
    assert!(
        child.try_wait().unwrap().is_none(),
        "the partial must come before the end"
    );

    let o = child.wait_with_output().unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{stdout}");
    assert!(stdout.contains("invariants held: yes"), "{stdout}");
    let v = read_json(&out.join("soak.json"));
    assert_eq!(v["complete"], true);
    assert_eq!(v["invariants_held"], true, "{}", v["violations"]);
    // Per hop, by sequence number: every sample sent before the in-flight
    // window is delivered or dropped with a cause; nothing arrives that was
    // not sent (or that the model lost), twice, or unrecorded.
    let n = |h: &serde_json::Value, k: &str| {
        h[k].as_u64()
            .unwrap_or_else(|| panic!("{k} is not a count in {h}"))
    };
    let hops = [
        "master_to_shim",
        "shim_to_slave",
        "slave_to_shim",
        "shim_to_master",
    ];
    let ends = ["forward", "backward"];
    let accounts = hops
        .iter()
        .map(|hop| (*hop, &v["hops"][hop]))
        .chain(ends.iter().map(|e| (*e, &v["end_to_end"][e])));
    for (name, h) in accounts {
        assert_eq!(h["held"], true, "{name}: {h}");
        for key in ["unexplained_loss", "phantom", "duplicates", "unrecorded"] {
            assert_eq!(n(h, key), 0, "{name}.{key}: {h}");
        }
        assert_eq!(
            n(h, "sent"),
            n(h, "delivered") + n(h, "dropped_by_model") + n(h, "dropped_by_policy"),
            "{name}: {h}"
        );
        assert!(n(h, "in_flight_at_stop") > 0, "{name}: {h}");
    }
    // The IPC legs lose nothing and keep order.
    for hop in ["master_to_shim", "slave_to_shim"] {
        let h = &v["hops"][hop];
        for key in ["dropped_by_model", "dropped_by_policy", "reordered"] {
            assert_eq!(n(h, key), 0, "{hop}.{key}: {h}");
        }
        assert_eq!(h["reorder_allowed"], false, "{hop}: {h}");
    }
    // The link legs (deliver_all, no relay): the model drops some, the
    // policy none, the 4096-sample line never overflows (at most 0.25 s of
    // 1 kHz commands are in it), and overtaking is allowed.
    for hop in ["shim_to_slave", "shim_to_master"] {
        let h = &v["hops"][hop];
        assert!(n(h, "dropped_by_model") > 0, "{hop}: {h}");
        assert_eq!(n(h, "dropped_by_policy"), 0, "{hop}: {h}");
        assert_eq!(n(h, "overflow"), 0, "{hop}: {h}");
        assert_eq!(h["reorder_policy"], "deliver_all", "{hop}: {h}");
        assert_eq!(h["reorder_allowed"], true, "{hop}: {h}");
    }
    // End to end, the same deliveries and losses as the link leg alone:
    // every sample the shim offered came from its sender.
    for (end, hop) in [("forward", "shim_to_slave"), ("backward", "shim_to_master")] {
        let (e, h) = (&v["end_to_end"][end], &v["hops"][hop]);
        for key in ["delivered", "dropped_by_model"] {
            assert_eq!(n(e, key), n(h, key), "{end}/{hop}.{key}");
        }
    }
    // Each cycle of a side publishes one sample: checked or in flight, the
    // sender's seqs are its cycles; and its cycles with the counted missed
    // deadlines are its grid to the stop (45 s: 45 000 points at 1 kHz,
    // 225 at 5 Hz; the last may fall at the stop), however loaded the box.
    for (side, hop, grid) in [
        ("master", "master_to_shim", 45_000),
        ("slave", "slave_to_shim", 225),
    ] {
        let h = &v["hops"][hop];
        let cycles = n(&v["cycles"], side);
        let missed = n(&v["missed_deadlines"], side);
        assert_eq!(
            n(h, "sent") + n(h, "in_flight_at_stop"),
            cycles,
            "{hop}: {h}"
        );
        assert!(
            (grid - 2..=grid).contains(&(cycles + missed)),
            "{side}: {cycles} cycles + {missed} missed of {grid}"
        );
    }
    for role in ["master", "slave", "shim"] {
        assert!(v["rss_kib_start"][role].as_u64().unwrap() > 0, "{role}");
        assert!(v["rss_kib_end"][role].as_u64().unwrap() > 0, "{role}");
        assert!(v["missed_deadlines"][role].is_u64(), "{role}");
        assert_eq!(v["steady_state_allocs"][role], 0, "{role}");
        check_intervals(
            &out.join(format!("processes/{role}-0.hlog")),
            role,
            5.0,
            45.0,
        );
    }
    assert!(v["rss_kib_start"]["max"].as_u64().unwrap() > 0);
    assert!(v["timing"]["master"]["wakeup_latency_us"]["p99"].is_f64());
    // The loop threads run on locked, prefaulted memory: a page fault in
    // the steady state is a bug whatever the link does.
    for role in ["master", "slave", "shim", "max"] {
        assert_eq!(v["minor_faults_steady_state"][role], 0, "{role}: {v}");
    }
}

#[test]
fn a_dead_process_breaks_the_soak() {
    let out = scratch("soak_kill");
    let mut child = soak(&out, &ns("soakkill"), "12s", "1s");
    let snap = out.join("processes/slave-snapshot.json");
    let began = Instant::now();
    let pid = loop {
        if let Ok(text) = std::fs::read_to_string(&snap) {
            let s: serde_json::Value = serde_json::from_str(&text).unwrap();
            break s["pid"].as_u64().unwrap();
        }
        assert!(
            began.elapsed() < Duration::from_secs(30),
            "no slave snapshot"
        );
        assert!(child.try_wait().unwrap().is_none(), "soak ended early");
        std::thread::sleep(Duration::from_millis(20));
    };
    // SAFETY: kill takes a pid and a signal number only.
    assert_eq!(unsafe { libc::kill(pid as i32, libc::SIGKILL) }, 0);
    let o = child.wait_with_output().unwrap();
    assert_eq!(
        o.status.code(),
        Some(1),
        "{}",
        String::from_utf8_lossy(&o.stdout)
    );
    let v = read_json(&out.join("soak.json"));
    assert_eq!(v["complete"], true);
    assert_eq!(v["invariants_held"], false);
    let violations = v["violations"].to_string();
    assert!(violations.contains("slave died"), "{violations}");
}
