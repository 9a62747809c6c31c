//! Faults between two hosts (see `testkit::hosts`): the bridge on host A or
//! on host B is killed (SIGKILL) and restarted, or the network goes down (the veth link
//! set down) and comes back. Both sides reach their safe state within the
//! configured bound (master: `runtime.feedback_timeout_s`; slave:
//! `runtime.command_timeout_s`, checked at its 5 Hz steps), recover when
//! the path returns, and every sample is accounted for per hop: what is
//! missing was lost in transit, and was sent while the path was down.

#![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test

use testkit::hosts::*;
use testkit::{col, csv_rows, now_ns, ns, scratch, watchdog_spans};

use std::path::Path;
use std::process::Child;
use std::time::Duration;

/// The bounds, from the config the test runs (rt-config/deterministic.toml).
struct Bounds {
    feedback_timeout_s: f64,
    command_timeout_s: f64,
    master_step_s: f64,
    slave_step_s: f64,
}

fn bounds(config: &Path) -> Bounds {
    let text = std::fs::read_to_string(config).unwrap();
    let v: toml::Value = toml::from_str(&text).unwrap();
    let f = |section: &str, key: &str| -> f64 {
        let x = &v[section][key];
        x.as_float()
            .or_else(|| x.as_integer().map(|i| i as f64))
            .unwrap_or_else(|| panic!("{section}.{key} in {}", config.display()))
    };
    Bounds {
        feedback_timeout_s: f("runtime", "feedback_timeout_s"),
        command_timeout_s: f("runtime", "command_timeout_s"),
        master_step_s: 1.0 / f("rates", "master_hz"),
        slave_step_s: 1.0 / f("rates", "slave_hz"),
    }
}

/// The one safe-state span of a process's rows: its start, the age of the
/// newest sample heard at that row and at the row before, and its end.
fn safe_span(csv: &Path, age_col: &str) -> (f64, f64, f64, Option<f64>) {
    let spans = watchdog_spans(csv);
    assert_eq!(spans.len(), 1, "{}: {spans:?}", csv.display());
    let (from, to) = spans[0];
    let (h, rows) = csv_rows(csv);
    let (t, age) = (col(&h, "t_s"), col(&h, age_col));
    let i = rows.iter().position(|r| r[t] == from).unwrap();
    assert!(i > 0, "{}: safe from the first row", csv.display());
    (from, rows[i][age], rows[i - 1][age], to)
}

struct Run {
    master: Child,
    slave: Child,
    bridges: Bridges,
    watch_a: (Child, Lines),
    watch_b: (Child, Lines),
    /// Stdout readers of restarted bridges, kept for the run.
    lines: Vec<Lines>,
}

/// Bridges, watchers on both hosts, slave on B, master on A; returns once
/// the master has run `warm_s`.
fn start(h: &Hosts, dir: &Path, config: &str, namespace: &str, warm_s: f64) -> Run {
    let bridges = Bridges::start(h, namespace, config, &[], dir, Duration::from_secs(30));
    let watch_a = start_status(&h.a, namespace, &dir.join("status-a.log"));
    let watch_b = start_status(&h.b, namespace, &dir.join("status-b.log"));
    let slave = spawn_side(&h.b, "slave", config, namespace, &dir.join("b"), dir);
    let master = spawn_side(&h.a, "master", config, namespace, &dir.join("a"), dir);
    let mut run = Run {
        master,
        slave,
        bridges,
        watch_a,
        watch_b,
        lines: Vec::new(),
    };
    let cycles = (warm_s * 1000.0) as u64;
    run.watch_a
        .1
        .wait_for("the master warm", Duration::from_secs(60), |l| {
            beat(l).is_some_and(|v| {
                v["role"] == "master"
                    && v["state"] == "running"
                    && v["cycle"].as_u64() >= Some(cycles)
            })
        });
    run
}

/// Waits for `role`'s heartbeat in `state` after `after_ns` on `lines`.
fn state_after(lines: &mut Lines, role: &str, state: &str, after_ns: u64) -> u64 {
    let l = lines.wait_for(&format!("{role} {state}"), Duration::from_secs(20), |l| {
        beat(l).is_some_and(|v| {
            v["role"] == role && v["state"] == state && v["t_ns"].as_u64() > Some(after_ns)
        })
    });
    beat(&l).unwrap()["t_ns"].as_u64().unwrap()
}

/// Lets the run finish and checks safe states, recovery and accounting.
///
/// The bounds are causal, never wall-clock slack: `down_ns` is taken before
/// the path is cut and `up_ns` before it is restored; `seen_up_ns` are the
/// stamps of the first `running` heartbeats observed after that (master,
/// slave). Each process must enter its safe state at its first step at
/// which the newest sample it heard is older than its configured timeout
/// (the bound counts from the last sample that got through, which a loaded
/// bridge may deliver some time after the cut), and not before the cut; it
/// must leave the safe state after the path returned and no later than the
/// heartbeat that showed it running again. Samples lost were sent after
/// the last one that kept the slave out of its safe state before the cut,
/// and before the later of those two heartbeats: after a network outage
/// the backlog TCP kept floods the far carrier's inbox (64 frames), which
/// drops what does not fit, samples sent just after the link returned
/// included, until the path has caught up.
#[allow(clippy::too_many_arguments)]
fn finish(
    mut run: Run,
    h: &Hosts,
    dir: &Path,
    config: &Path,
    down_ns: u64,
    up_ns: u64,
    seen_up_ns: [u64; 2],
    what: &str,
) {
    let timeout = Duration::from_secs(60);
    assert!(wait_exit(&mut run.master, "master", timeout).success());
    assert!(wait_exit(&mut run.slave, "slave", timeout).success());
    interrupt(&mut run.watch_a.0, "status A");
    interrupt(&mut run.watch_b.0, "status B");
    run.bridges.interrupt();

    let b = bounds(config);
    let (ra, rb) = (dir.join("a"), dir.join("b"));
    let rel_a = |t: u64| {
        let start = result(&ra, "master")["start_at_ns"].as_u64().unwrap();
        (t as f64 - start as f64) * 1e-9
    };
    let rel_b = |t: u64| {
        let start = result(&rb, "slave")["start_at_ns"].as_u64().unwrap();
        (t as f64 - start as f64) * 1e-9
    };
    for (csv, age_col, timeout_s, step_s, rel, seen, role) in [
        (
            ra.join("master-0.csv"),
            "feedback_age_s",
            b.feedback_timeout_s,
            b.master_step_s,
            &rel_a as &dyn Fn(u64) -> f64,
            seen_up_ns[0],
            "master",
        ),
        (
            rb.join("slave-0.csv"),
            "command_age_s",
            b.command_timeout_s,
            b.slave_step_s,
            &rel_b as &dyn Fn(u64) -> f64,
            seen_up_ns[1],
            "slave",
        ),
    ] {
        let (down_s, up_s, seen_s) = (rel(down_ns), rel(up_ns), rel(seen));
        let (from, age, age_before, to) = safe_span(&csv, age_col);
        let eps = 1e-6;
        // Safe at the first step past the configured timeout.
        assert!(
            age > timeout_s && age_before <= timeout_s + eps,
            "{what}: {role} safe at {from:.3} s with the newest sample {age:.3} s old \
             ({age_before:.3} s a step before), timeout {timeout_s} s"
        );
        // ... of the newest sample that got through: not before the cut
        // (the path was whole until then), however late a loaded bridge
        // delivered what was already past the cut point.
        let heard = from - age;
        assert!(
            heard > 0.0 && from > down_s,
            "{what}: {role} last heard at {heard:.3} s, safe at {from:.3} s, path cut at {down_s:.3} s"
        );
        let to = to.unwrap_or_else(|| panic!("{what}: {role} never recovered"));
        assert!(
            to >= up_s - step_s && to <= seen_s + step_s,
            "{what}: {role} recovered at {to:.3} s, path back at {up_s:.3} s, \
             seen running at {seen_s:.3} s"
        );
        eprintln!(
            "{what}: {role} last heard {heard:.3} s, safe {from:.3}..{to:.3} s \
             (cut {down_s:.3} s, back {up_s:.3} s, seen running {seen_s:.3} s)"
        );
    }
    let (down_s, up_s) = (rel_a(down_ns), rel_a(up_ns));
    let seen_s = rel_a(seen_up_ns[0].max(seen_up_ns[1]));
    let bnd = b;
    let v = account(config, &[&ra, &rb]);
    assert_eq!(v["invariants_held"], true, "{v:#}");
    let m2s = hop(&v, "master_to_slave");
    let lost = m2s["lost_in_transit"].as_u64().unwrap();
    // A killed bridge loses what it held and what was sent while it was
    // gone; a link that goes down may lose nothing (TCP keeps the bytes and
    // resends them when the link returns): then all of it came late.
    if what.contains("killed") {
        assert!(
            lost > 0,
            "{what}: nothing lost while the bridge was gone? {m2s}"
        );
    }
    for name in ["master_to_slave", "slave_to_master"] {
        let a = &hop(&v, name)["account"];
        assert_eq!(a["unexplained_loss"], 0, "{what}: {name}: {a}");
        assert_eq!(a["phantom"], 0, "{what}: {name}: {a}");
        assert_eq!(a["duplicates"], 0, "{what}: {name}: {a}");
    }
    // Lost only around the outage (sent from just before it, in the pipe
    // when it broke, to the recovery seen), or dropped by a carrier's inbox
    // while its bridge was busy (discovering, or draining a backlog), which
    // the bridge reports: every other loss is a failure.
    let reported = reported_drops(dir);
    let mut outside = 0;
    let seqs = m2s["lost_seqs"].as_array().unwrap();
    for (r, q) in m2s["lost_sent_s"].as_array().unwrap().iter().zip(seqs) {
        let (a, b) = (r[0].as_f64().unwrap(), r[1].as_f64().unwrap());
        if !(a >= down_s - bnd.command_timeout_s && b <= seen_s) {
            outside += q[1].as_u64().unwrap() - q[0].as_u64().unwrap() + 1;
            eprintln!(
                "{what}: lost {a:.3}..{b:.3} s outside the outage {down_s:.3}..{up_s:.3} s \
                 (recovery seen at {seen_s:.3} s)"
            );
        }
    }
    assert!(
        outside <= reported,
        "{what}: {outside} sample(s) lost outside the outage, the bridges reported {reported} \
         dropped inbound frame(s)"
    );
    let a = &m2s["account"];
    eprintln!(
        "{what}: master_to_slave sent {} = delivered {} + lost in transit {lost} (+ {} in flight at the stop)",
        a["sent"], a["delivered"], a["in_flight_at_stop"]
    );
    h.assert_clean();
}

/// Kills (SIGKILL) the bridge on host B (`on_b`) or A, waits for both
/// sides' safe state, starts it again and waits for both to run again.
fn kill_bridge(tag: &str, on_b: bool) {
    let h = Hosts::new(tag);
    let dir = scratch(tag);
    let config = bridged_config(&dir, 9.0, "shim = \"none\"", "");
    let cfg = config.to_str().unwrap();
    let namespace = ns(tag);
    let mut run = start(&h, &dir, cfg, &namespace, 2.0);
    let down_ns = now_ns();
    let victim = if on_b {
        &mut run.bridges.b
    } else {
        &mut run.bridges.a
    };
    victim.kill().unwrap();
    victim.wait().unwrap();
    state_after(&mut run.watch_a.1, "master", "safe_state", down_ns);
    state_after(&mut run.watch_b.1, "slave", "safe_state", down_ns);
    let up_ns = now_ns();
    let b = &mut run.bridges;
    let (host, args, slot, log) = if on_b {
        (&h.b, &b.b_args, &mut b.b, "bridge-b2.log")
    } else {
        (&h.a, &b.a_args, &mut b.a, "bridge-a2.log")
    };
    let (child, lines) = start_bridge(host, args, &dir.join(log));
    *slot = child;
    run.lines.push(lines);
    let seen = [
        state_after(&mut run.watch_a.1, "master", "running", up_ns),
        state_after(&mut run.watch_b.1, "slave", "running", up_ns),
    ];
    let what = if on_b {
        "bridge B killed"
    } else {
        "bridge A killed"
    };
    finish(run, &h, &dir, &config, down_ns, up_ns, seen, what);
}

#[test]
fn killing_the_bridge_on_host_a_makes_both_sides_safe_and_a_restart_recovers() {
    kill_bridge("bkilla", false);
}

#[test]
fn killing_the_bridge_on_host_b_makes_both_sides_safe_and_a_restart_recovers() {
    kill_bridge("bkillb", true);
}

#[test]
fn taking_the_network_down_makes_both_sides_safe_and_they_recover_when_it_returns() {
    let h = Hosts::new("netdown");
    let dir = scratch("netdown");
    let config = bridged_config(&dir, 9.0, "shim = \"none\"", "");
    let cfg = config.to_str().unwrap();
    let namespace = ns("netdown");
    let mut run = start(&h, &dir, cfg, &namespace, 2.0);
    let down_ns = now_ns();
    h.link(false);
    state_after(&mut run.watch_a.1, "master", "safe_state", down_ns);
    state_after(&mut run.watch_b.1, "slave", "safe_state", down_ns);
    let up_ns = now_ns();
    h.link(true);
    let seen = [
        state_after(&mut run.watch_a.1, "master", "running", up_ns),
        state_after(&mut run.watch_b.1, "slave", "running", up_ns),
    ];
    finish(run, &h, &dir, &config, down_ns, up_ns, seen, "network down");
}
