//! `telepass run` end to end: three real processes over iceoryx2, the master
//! at 1 kHz and the slave at 5 Hz, with the timing section of report.json.

#![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test

use testkit::*;

fn assert_percentiles(v: &serde_json::Value, what: &str) {
    for k in ["p50", "p99", "p999", "max"] {
        assert!(v[k].as_f64().is_some(), "{what}.{k} missing: {v}");
    }
    assert!(v["count"].as_u64().unwrap() > 0, "{what} is empty: {v}");
    assert!(v["p50"].as_f64().unwrap() <= v["max"].as_f64().unwrap());
}

/// A loop's rate and period against its own grid of `period_us`: each
/// wake is its deadline plus a wake-up latency in [0, L] (L the run's
/// maximum), so the span of `cycles` wakes covers `cycles − 1` periods plus
/// the missed deadlines, ± L; a period without a missed deadline lies in
/// [T − L, T + L], and when those are more than half, so does the median.
/// Histogram values are within 0.1 % (3 significant digits).
fn check_grid_timing(name: &str, l: &serde_json::Value, period_us: f64) {
    let cycles = l["cycles"].as_u64().unwrap() as f64;
    let missed = l["missed_deadlines"].as_u64().unwrap() as f64;
    let lat_us = l["wakeup_latency_us"]["max"].as_f64().unwrap();
    let (t_s, lat_s) = (period_us * 1e-6, lat_us * 1e-6);
    let rate = l["rate_hz"].as_f64().unwrap();
    let (lo, hi) = (
        (cycles - 1.0) / ((cycles - 1.0 + missed) * t_s + lat_s),
        (cycles - 1.0) / ((cycles - 1.0) * t_s - lat_s),
    );
    assert!(
        (lo * 0.999..=hi * 1.001).contains(&rate),
        "{name} rate {rate} Hz outside {lo}..{hi} ({cycles} cycles, {missed} missed, L {lat_us} µs)"
    );
    let p = &l["period_us"];
    assert_eq!(
        p["count"].as_u64().unwrap() as f64,
        cycles - 1.0,
        "{name}: {p}"
    );
    let min = p["min"].as_f64().unwrap();
    assert!(
        min >= (period_us - lat_us) * 0.999,
        "{name} period {p}, L {lat_us} µs"
    );
    if 2.0 * missed < cycles - 1.0 {
        let p50 = p["p50"].as_f64().unwrap();
        assert!(
            ((period_us - lat_us) * 0.999..=(period_us + lat_us) * 1.001).contains(&p50),
            "{name} period p50 {p50} µs, L {lat_us} µs"
        );
    }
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
    // rate and the period are judged against the run's own misses and
    // wake-up latencies, not against a fixed window.
    let cycles = master["cycles"].as_u64().unwrap();
    let missed = master["missed_deadlines"].as_u64().unwrap();
    assert!(
        (2998..=3000).contains(&(cycles + missed)),
        "master {cycles} + {missed}"
    );
    let slave = &t["slave"];
    let steps = slave["cycles"].as_u64().unwrap();
    let missed_steps = slave["missed_deadlines"].as_u64().unwrap();
    assert!(
        (14..=15).contains(&(steps + missed_steps)),
        "slave {steps} + {missed_steps}"
    );
    for (name, l) in [("master", master), ("slave", slave)] {
        assert!(l["missed_deadlines"].as_u64().is_some());
        assert_percentiles(
            &l["wakeup_latency_us"],
            &format!("{name}.wakeup_latency_us"),
        );
        assert_percentiles(&l["exec_time_us"], &format!("{name}.exec_time_us"));
        assert_percentiles(&l["period_us"], &format!("{name}.period_us"));
    }
    check_grid_timing("master", master, 1000.0);
    check_grid_timing("slave", slave, 200_000.0);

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
    // All but, at most, the last step's: the shim stops on the same
    // instant and may not have drained it (once in CI: 2999 of 3000; the
    // soak's accounting books such a sample in flight at the stop).
    let (sent, delivered) = (
        m2s["sent"].as_u64().unwrap(),
        m2s["delivered"].as_u64().unwrap(),
    );
    assert!(
        delivered <= sent && sent - delivered <= 1,
        "{delivered} of {sent} delivered"
    );
    // The shim's link (constant 0.1 s, no loss): each command it took is
    // released to the slave or still in the delay line at the stop.
    let fwd = &run["link"]["forward"];
    let n = |v: &serde_json::Value| v.as_u64().unwrap();
    assert_eq!(n(&fwd["sent"]), delivered, "{fwd}");
    for k in ["lost_by_model", "dropped_late", "superseded", "overflow"] {
        assert_eq!(n(&fwd[k]), 0, "{k}: {fwd}");
    }
    assert_eq!(
        n(&fwd["delivered"]) + n(&fwd["in_flight"]),
        delivered,
        "{fwd}"
    );
    let s2s = n(&t["hops"]["shim_to_slave"]["sent"]);
    assert_eq!(s2s, n(&fwd["delivered"]));
    // In flight: the commands sent in the last 0.1 s (the grid's 100 less
    // any the master missed there), and at most those sent in the shim's
    // last wake-up gap before it.
    let shim_gap_ms = (t["shim"]["period_us"]["max"].as_f64().unwrap()
        + t["shim"]["release_lateness_us"]["max"].as_f64().unwrap())
        / 1000.0;
    let in_flight = n(&fwd["in_flight"]);
    assert!(
        in_flight + missed + (sent - delivered) >= 100
            && in_flight <= 101 + shim_gap_ms.ceil() as u64,
        "{in_flight} in flight, {missed} missed, shim gap {shim_gap_ms} ms"
    );
    assert_percentiles(&t["shim"]["delay_error_us"], "shim.delay_error_us");
    // A command is used at the first slave step after the shim released it
    // (0.1 s + the shim's delay error after it was sent), before the next
    // command (one master period and execution later) was released: so
    // 0.1 s ≤ e2e < 0.1 s + delay error + master period + execution, each
    // the run's own maximum (histograms: 0.1 % relative precision).
    let e2e = &t["e2e"]["command_us"];
    let us = |v: &serde_json::Value| v.as_f64().unwrap();
    let upper = 100_000.0
        + us(&t["shim"]["forward"]["delay_error_us"]["max"])
        + us(&master["period_us"]["max"])
        + us(&master["exec_time_us"]["max"]);
    assert!(
        us(&e2e["min"]) >= 100_000.0 * 0.999 && us(&e2e["max"]) <= upper * 1.001,
        "command e2e {e2e}, bound {upper} µs"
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
