//! With a deterministic link (constant 0.1 s delay, no loss, no noise) the
//! real-time run's metrics agree with its simulated twin.
//!
//! Tolerance: ±5 % on human effort and on each IAE. Measured on this 2-core
//! box (debug build, other jobs running): 0.1 % on effort, 0.1–0.4 % on the
//! IAEs. They cannot agree exactly: in the simulator a sample due at the very
//! instant of a step is always seen by that step; in real time the sender
//! publishes some tens of µs after its deadline and the shim releases it
//! after its own wake-up latency, so such a sample sometimes lands just
//! after the receiver's step and is used one period later (1 ms for the
//! master, 200 ms for the slave). The plants then see slightly different
//! inputs; the integrals drift apart by a fraction of a percent.

#![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test

use testkit::*;

const TOLERANCE: f64 = 0.05;

#[test]
fn realtime_metrics_match_the_simulator() {
    let dir = scratch("vs_sim");
    let config = det_config(&dir, 3.0, &[]);
    let sim_out = dir.join("sim");
    let rt_out = dir.join("rt");
    let o = telepass(&[
        "sim",
        "--config",
        config.to_str().unwrap(),
        "--out",
        sim_out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = telepass(&[
        "run",
        "--config",
        config.to_str().unwrap(),
        "--out",
        rt_out.to_str().unwrap(),
        "--namespace",
        &ns("vs_sim"),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (sim, rt) = (report(&sim_out), report(&rt_out));
    let (sim_runs, rt_runs) = (
        sim["runs"].as_array().unwrap(),
        rt["runs"].as_array().unwrap(),
    );
    assert_eq!(sim_runs.len(), 2, "off and ptdpc");
    assert_eq!(rt_runs.len(), 2, "off and ptdpc");
    for (s, r) in sim_runs.iter().zip(rt_runs) {
        assert_eq!(s["pc"], r["pc"]);
        for key in [
            "human_effort_nms",
            "iae_command_rad_s",
            "iae_command_without_pc_rad_s",
            "iae_actual_rad_s",
        ] {
            let (a, b) = (s[key].as_f64().unwrap(), r[key].as_f64().unwrap());
            let rel = (b - a).abs() / a.abs();
            assert!(
                rel <= TOLERANCE,
                "pc {}: {key} sim {a} vs real time {b} ({:.2} %)",
                s["pc"],
                rel * 100.0
            );
        }
        // Same number of steps on both sides.
        assert_eq!(s["metrics"]["slave_steps"], r["metrics"]["slave_steps"]);
        let (ms, mr) = (
            s["metrics"]["master_steps"].as_u64().unwrap(),
            r["metrics"]["master_steps"].as_u64().unwrap(),
        );
        // The steps the real master did not take are its missed deadlines
        // (how many depends on the machine's load, not on the code).
        let missed = r["timing"]["master"]["missed_deadlines"].as_u64().unwrap();
        assert!(
            (ms.saturating_sub(2)..=ms).contains(&(mr + missed)),
            "master steps {ms} (sim) vs {mr} + {missed} missed (real time)"
        );
    }
}
