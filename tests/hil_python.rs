//! The Python drivers a lab starts from (`examples/python/wheel_device.py`,
//! `vehicle_device.py`, on iceoryx2's Python bindings) drive a real
//! `telepass run` whose `[hardware]` says "device" for both sides: the run
//! waits for their `active` heartbeats, both sides read fresh states every
//! step, the drivers take every command, and SIGTERM leaves them at zero.

#![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test

use std::io::{BufRead, BufReader};
use std::process::{Child, Command, Stdio};

use serde_json::Value;
use testkit::*;

fn driver(name: &str, namespace: &str) -> (Child, BufReader<std::process::ChildStdout>) {
    let script = format!("{}/examples/python/{name}.py", env!("CARGO_MANIFEST_DIR"));
    let mut child = Command::new("python3")
        .args([&script, "--namespace", namespace])
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("spawn python3 (with `pip install \"iceoryx2==0.10.*\"`, as .ci/run does)");
    let mut out = BufReader::new(child.stdout.take().unwrap());
    let mut line = String::new();
    out.read_line(&mut line).unwrap();
    assert_eq!(line.trim(), "ready", "{name} did not start");
    (child, out)
}

/// SIGTERM, then the driver's JSON summary line.
fn stop(mut child: Child, mut out: BufReader<std::process::ChildStdout>) -> Value {
    signal(child.id(), libc::SIGTERM);
    let mut text = String::new();
    std::io::Read::read_to_string(&mut out, &mut text).unwrap();
    assert!(child.wait().unwrap().success(), "{text}");
    let last = text.lines().rev().find(|l| l.starts_with('{')).unwrap();
    serde_json::from_str(last).unwrap()
}

#[test]
fn the_python_drivers_serve_a_run() {
    let dir = scratch("hil_python");
    let config = det_config(&dir, 2.0, &[]);
    let mut text = std::fs::read_to_string(&config).unwrap();
    text.push_str("\n[hardware]\nwheel = \"device\"\nvehicle = \"device\"\n");
    std::fs::write(&config, text).unwrap();
    let namespace = ns("hil_python");
    let out = dir.join("out");
    let (wheel, wheel_out) = driver("wheel_device", &namespace);
    let (vehicle, vehicle_out) = driver("vehicle_device", &namespace);
    let o = run_with(&config, &out, &namespace, "ptdpc", &[]);
    let (w, v) = (stop(wheel, wheel_out), stop(vehicle, vehicle_out));
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let side = |role: &str| -> Value {
        let path = out.join(format!("ptdpc/processes/{role}-0.json"));
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
    };
    let (master, slave) = (side("master"), side("slave"));
    for (d, kind) in [(&master["device"], "wheel"), (&slave["device"], "vehicle")] {
        assert_eq!(d["device"], kind);
        assert!(d["states_accepted"].as_u64().unwrap() > 0, "{d}");
        assert_eq!(d["states_received"], d["states_accepted"], "{d}");
        assert_eq!(d["rejected"]["non_finite"], 0);
    }
    // A Python loop on a loaded 2-core machine misses cycles: allow the
    // master a few stale steps, never the slave (100 Hz states, 5 Hz steps).
    let stale = master["device"]["stale_steps"].as_u64().unwrap();
    assert!(stale < 100, "{}", master["device"]);
    assert_eq!(slave["device"]["stale_steps"], 0, "{}", slave["device"]);
    // The drivers took every command the sides sent and rejected none.
    assert_eq!(w["rejected"], 0, "{w}");
    assert_eq!(v["rejected"], 0, "{v}");
    assert_eq!(w["commands"], master["device"]["commands_sent"], "{w}");
    assert_eq!(v["commands"], slave["device"]["commands_sent"], "{v}");
    assert!(w["latency_us"]["count"].as_u64().unwrap() > 1000, "{w}");
    assert_eq!(w["final_torque_nm"], 0.0);
    assert_eq!(v["final_speed_m_s"], 0.0);
    assert!(leftovers(&namespace).is_empty());
}
