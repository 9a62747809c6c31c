//! `telepass run` end to end: three real processes over iceoryx2, the master
//! at 1 kHz and the slave at 5 Hz, with the timing section of report.json.

#![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test

mod runtime_util;
use runtime_util::*;

fn assert_percentiles(v: &serde_json::Value, what: &str) {
    for k in ["p50", "p99", "p999", "max"] {
        assert!(v[k].as_f64().is_some(), "{what}.{k} missing: {v}");
    }
    assert!(v["count"].as_u64().unwrap() > 0, "{what} is empty: {v}");
    assert!(v["p50"].as_f64().unwrap() <= v["max"].as_f64().unwrap());
}

#[test]
fn three_second_run_reports_rates_histograms_and_outputs() {
    let dir = scratch("run3");
    let config = det_config(&dir, 10.0, &[]);
    let out = dir.join("out");
    let o = telepass(&[
        "run",
        "--config",
        config.to_str().unwrap(),
        "--duration",
        "3s",
        "--pc",
        "ptdpc",
        "--out",
        out.to_str().unwrap(),
        "--namespace",
        &ns("run3"),
    ]);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    // The metrics table and the percentile tables are printed.
    assert!(stdout.contains("human effort (Nms)"), "{stdout}");
    assert!(stdout.contains("master wake-up latency"), "{stdout}");
    assert!(stdout.contains("p99.9 µs"), "{stdout}");

    let r = report(&out);
    assert_eq!(r["config"]["experiment"]["duration_s"], 3.0);
    let run = &r["runs"][0];
    assert_eq!(run["pc"], "ptdpc");
    let t = &run["timing"];
    let master = &t["master"];
    // Every 1 ms grid point of the 3 s run is a cycle or a counted missed
    // deadline; how many are missed depends on the machine's load, so the
    // rate check is loose and the accounting exact.
    let cycles = master["cycles"].as_u64().unwrap();
    let missed = master["missed_deadlines"].as_u64().unwrap();
    assert!(
        (2998..=3000).contains(&(cycles + missed)),
        "master {cycles} + {missed}"
    );
    let rate = master["rate_hz"].as_f64().unwrap();
    assert!((850.0..=1001.0).contains(&rate), "master rate {rate}");
    let slave = &t["slave"];
    let steps = slave["cycles"].as_u64().unwrap();
    let missed = slave["missed_deadlines"].as_u64().unwrap();
    assert!(
        (14..=15).contains(&(steps + missed)),
        "slave {steps} + {missed}"
    );
    let rate = slave["rate_hz"].as_f64().unwrap();
    assert!((4.0..=5.01).contains(&rate), "slave rate {rate}");
    for (name, l) in [("master", master), ("slave", slave)] {
        assert!(l["missed_deadlines"].as_u64().is_some());
        assert_percentiles(
            &l["wakeup_latency_us"],
            &format!("{name}.wakeup_latency_us"),
        );
        assert_percentiles(&l["exec_time_us"], &format!("{name}.exec_time_us"));
        assert_percentiles(&l["period_us"], &format!("{name}.period_us"));
    }
    // A 1 kHz period is 1000 µs at the median.
    let p50 = master["period_us"]["p50"].as_f64().unwrap();
    assert!((p50 - 1000.0).abs() < 50.0, "master period p50 {p50}");

    for hop in [
        "master_to_shim",
        "shim_to_slave",
        "slave_to_shim",
        "shim_to_master",
    ] {
        let h = &t["hops"][hop];
        for k in ["sent", "delivered", "dropped", "rejected"] {
            assert!(h[k].as_u64().is_some(), "hops.{hop}.{k}: {h}");
        }
        assert_eq!(h["rejected"], 0, "{hop}");
        assert_percentiles(&h["latency_us"], &format!("hops.{hop}.latency_us"));
    }
    // Master → shim: every command the master sent reached the shim.
    let m2s = &t["hops"]["master_to_shim"];
    assert_eq!(m2s["sent"].as_u64().unwrap(), cycles);
    assert_eq!(m2s["delivered"], m2s["sent"]);
    // With a constant 0.1 s delay the shim releases all but the last 0.1 s.
    let s2s = t["hops"]["shim_to_slave"]["sent"].as_u64().unwrap();
    assert!(
        (cycles - 110..=cycles - 90).contains(&s2s),
        "{s2s} of {cycles}"
    );
    assert_percentiles(&t["shim"]["delay_error_us"], "shim.delay_error_us");
    // Commands reach the slave about 0.1 s after they were sent.
    let e2e = t["e2e"]["command_us"]["p50"].as_f64().unwrap();
    assert!(
        (100_000.0..101_500.0).contains(&e2e),
        "command e2e {e2e} µs"
    );

    for role in ["master", "slave", "shim"] {
        let rt = &r["realtime"][role];
        assert!(rt["policy"].is_string(), "realtime.{role}: {rt}");
        assert!(rt["not_applied"].is_array(), "realtime.{role}: {rt}");
    }
    assert_eq!(r["faults"], serde_json::json!([]));

    // The same files as `telepass sim`, plus each process's results and .hlog.
    let (header, rows) = csv_rows(&out.join("ptdpc/master.csv"));
    assert_eq!(header[0], "t_s");
    assert_eq!(rows.len() as u64, cycles);
    let (_, rows) = csv_rows(&out.join("ptdpc/slave.csv"));
    assert_eq!(rows.len() as u64, steps);
    assert!(out.join("plots").is_dir());
    for role in ["master", "slave", "shim"] {
        let hlog = out.join(format!("ptdpc/processes/{role}-0.hlog"));
        let text = std::fs::read_to_string(&hlog).unwrap();
        assert!(
            text.contains(&format!("Tag={role}_wakeup_latency")),
            "{hlog:?}"
        );
    }
}

#[test]
fn bad_duration_is_a_clear_error() {
    let o = telepass(&["run", "--duration", "3x", "--namespace", &ns("baddur")]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("\"3x\"") && err.contains("unit"), "{err}");
}
