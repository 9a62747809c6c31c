//! The Rust example of a lab's own wheel compiled into the master
//! (`examples/rust/lab_wheel.rs`): it passes the conformance suite, and it
//! runs as the master of a real deployment beside `telepass shim` and
//! `telepass slave`.

#![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test

use std::path::PathBuf;
use std::process::{Command, Stdio};

use testkit::*;

/// `cargo test` builds the examples beside the binary.
fn example() -> PathBuf {
    let dir = std::path::Path::new(bin()).parent().unwrap();
    let p = dir.join("examples").join("lab_wheel");
    assert!(
        p.exists(),
        "{} is missing: `cargo test` builds it (or `cargo build --example lab_wheel`)",
        p.display()
    );
    p
}

#[test]
fn the_lab_wheel_conforms() {
    let o = Command::new(example())
        .arg("--conformance")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(
        String::from_utf8_lossy(&o.stdout).trim(),
        "lab_wheel: conforms"
    );
}

#[test]
fn the_lab_wheel_runs_as_the_master_of_a_deployment() {
    let dir = scratch("lab_wheel");
    let config = det_config(&dir, 2.0, &[]);
    let results = dir.join("results");
    // By hand: the processes clean up after themselves (the last to
    // leave), and the guard checks it on drop.
    let guard = protocol::TestNamespace::new(ns("lab_wheel"));
    let namespace = guard.as_str().to_string();
    let common = [
        "--config",
        config.to_str().unwrap(),
        "--namespace",
        &namespace,
        "--result-dir",
        results.to_str().unwrap(),
    ];
    let side = |role: &str| {
        let mut args = vec![role, "--pc", "ptdpc"];
        args.extend_from_slice(&common);
        spawn(&args)
    };
    let shim = side("shim");
    let slave = side("slave");
    let master = Command::new(example())
        .args(common)
        .arg("--start-now")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let m = master.wait_with_output().unwrap();
    assert!(m.status.success(), "{}", String::from_utf8_lossy(&m.stderr));
    for (role, child) in [("slave", slave), ("shim", shim)] {
        let o = wait_output(child);
        assert!(
            o.status.success(),
            "{role}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
    }
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(results.join("master-0.json")).unwrap())
            .unwrap();
    assert_eq!(r["stopped_by"], "duration", "{r}");
    assert!(r["loop_timing"]["cycles"].as_u64().unwrap() >= 1500, "{r}");
    // Nobody holds the lab's wheel (its "driver" has no hand): it stays at
    // rest while the task moves on, which the simulated wheel with the
    // operator's hand would not; it has no rim sensor, so the rows say 0;
    // and the slave's feedback came back through the shim all along.
    let (h, rows) = csv_rows(&results.join("master-0.csv"));
    let col_of = |name: &str| col(&h, name);
    let (f_h, x, x_hd, wd) = (
        col_of("f_h_nm"),
        col_of("x_m_rad"),
        col_of("x_hd_rad"),
        col_of("watchdog"),
    );
    assert!(rows.len() >= 1500);
    assert!(rows.iter().all(|row| row[f_h] == 0.0 && row[x] == 0.0));
    assert!(
        rows.iter().any(|row| row[x_hd].abs() > 0.01),
        "the task never moved"
    );
    assert!(
        rows.iter().all(|row| row[wd] == 0.0),
        "the feedback watchdog tripped"
    );
}
