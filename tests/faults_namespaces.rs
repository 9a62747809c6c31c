//! Two deployments on one machine at once, in different namespaces, with
//! different link delays: neither sees the other's samples. Each report's
//! hops deliver what its own senders sent, nothing more, nothing rejected (a
//! foreign sample would be an extra, a duplicate or a backwards sequence
//! number), and each telemetry shows its own delay.

#![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test

use testkit::*;

use std::path::Path;

/// Run time of the slave's first step that had a command.
fn first_command_s(out: &Path) -> f64 {
    let (h, rows) = csv_rows(&out.join("ptdpc/slave.csv"));
    let (t, age) = (col(&h, "t_s"), col(&h, "command_age_s"));
    rows.iter().find(|r| r[age] >= 0.0).unwrap()[t]
}

#[test]
fn concurrent_namespaces_never_see_each_other() {
    let runs: Vec<_> = [("nsa", "0.1"), ("nsb", "0.3")]
        .into_iter()
        .map(|(name, delay)| {
            let dir = scratch(name);
            let config = det_config(
                &dir,
                2.0,
                &[
                    ("link.forward", "delay_s", delay),
                    ("link.backward", "delay_s", delay),
                ],
            );
            let out = dir.join("out");
            let namespace = ns(name);
            let child = spawn_run(&config, &out, &namespace, "ptdpc");
            (dir, out, namespace, child)
        })
        .collect();
    let mut outs = Vec::new();
    for (dir, out, namespace, child) in runs {
        let o = wait_output(child);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stdout));
        outs.push((dir, out, namespace));
    }
    for (_dir, out, namespace) in &outs {
        let r = report(out);
        let hops = &r["runs"][0]["timing"]["hops"];
        for hop in [
            "master_to_shim",
            "shim_to_slave",
            "slave_to_shim",
            "shim_to_master",
        ] {
            let h = &hops[hop];
            assert_eq!(h["rejected"], 0, "{namespace} {hop}: {h}");
            // Nothing extra arrived; at most the last sample or two, sent
            // as the receiver stopped at the end, went undelivered.
            let (sent, delivered) = (
                h["sent"].as_u64().unwrap(),
                h["delivered"].as_u64().unwrap(),
            );
            assert!(
                delivered <= sent && delivered + 2 >= sent,
                "{namespace} {hop}: {h}"
            );
        }
        // One deployment's own count, not two: each side sends one sample
        // per cycle of its own loop, and its cycles and counted missed
        // deadlines make up its grid of 2 s (2000 points at 1 kHz, 10 at
        // 5 Hz; the last may fall at the stop), however loaded the box.
        let timing = &r["runs"][0]["timing"];
        for (side, hop, grid) in [
            ("master", "master_to_shim", 2000),
            ("slave", "slave_to_shim", 10),
        ] {
            let n = |v: &serde_json::Value| v.as_u64().unwrap();
            let (cycles, missed) = (
                n(&timing[side]["cycles"]),
                n(&timing[side]["missed_deadlines"]),
            );
            assert_eq!(n(&hops[hop]["sent"]), cycles, "{namespace} {hop}");
            assert!(
                (grid - 2..=grid).contains(&(cycles + missed)),
                "{namespace} {side}: {cycles} + {missed} of {grid}"
            );
        }
        assert_eq!(leftovers(namespace), Vec::<std::path::PathBuf>::new());
    }
    // Commands first reach the slave one link delay after the start: at its
    // first step after 0.1 s (0.2 s) for one, after 0.3 s (0.4 s) for the other.
    assert_eq!(first_command_s(&outs[0].1), 0.2);
    assert_eq!(first_command_s(&outs[1].1), 0.4);
}
