//! kill -9 of the slave mid-run: the supervisor reports the crash and
//! restarts the slave, which joins the run in progress; the master's
//! feedback watchdog trips (safe state) and clears once feedback returns.

#![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test

mod runtime_util;
use runtime_util::*;

use protocol::Role;

#[test]
fn killed_slave_trips_master_watchdog_and_recovers_after_restart() {
    let dir = scratch("kill");
    // The 0.3 s feedback timeout (above the 0.2 s slave period) is shorter
    // than the restart gap, so the watchdog must trip.
    let config = det_config(&dir, 5.0, &[("runtime", "feedback_timeout_s", "0.3")]);
    let out = dir.join("out");
    let namespace = ns("kill");
    let watcher = Watcher::new(&namespace);
    let run = spawn_run(&config, &out, &namespace, "ptdpc");
    // Kill the slave outright 10 ms before its step at 1.2 s: its last
    // feedback left at 1.0 s, and the restarted slave cannot publish before
    // its step at 1.4 s, so the master sees ≥ 0.4 s without feedback.
    let start_at = start_at_ns(watcher.node(), &namespace);
    let slave = watcher.running(Role::Slave, 1);
    sleep_until_mono(start_at + 1_190_000_000);
    // SAFETY: kill takes a pid and a signal number only.
    assert_eq!(unsafe { libc::kill(slave.pid as i32, libc::SIGKILL) }, 0);
    let o = wait_output(run);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{stdout}");
    assert!(stdout.contains("fault: slave"), "{stdout}");

    let r = report(&out);
    let faults = r["faults"].as_array().unwrap();
    assert_eq!(faults.len(), 1, "{faults:?}");
    let f = &faults[0];
    assert_eq!(f["process"], "slave");
    assert_eq!(f["exit"], "signal 9 (SIGKILL)");
    let at_s = f["at_s"].as_f64().unwrap();
    assert!((1.19..1.5).contains(&at_s), "at_s {at_s}");
    let restarted = f["restarted_at_s"].as_f64().unwrap();
    assert!(
        restarted > at_s && restarted < at_s + 2.0,
        "restarted {restarted}"
    );
    let safe = f["safe_state_s"].as_f64().unwrap();
    assert!(safe > 0.0 && safe < 2.0, "safe state {safe}");

    // The master's rows show the safe state after the crash and its end.
    let (h, rows) = csv_rows(&out.join("ptdpc/master.csv"));
    let (t, wd) = (col(&h, "t_s"), col(&h, "watchdog"));
    let tripped: Vec<f64> = rows.iter().filter(|r| r[wd] == 1.0).map(|r| r[t]).collect();
    assert!(!tripped.is_empty(), "master watchdog never tripped");
    assert!(
        tripped[0] >= at_s - 0.5,
        "tripped before the crash: {}",
        tripped[0]
    );
    let last_trip = tripped[tripped.len() - 1];
    assert!(
        rows.iter().any(|r| r[t] > last_trip && r[wd] == 0.0),
        "master never recovered"
    );
    let trip_s = tripped.len() as f64 * 1e-3;
    assert!(
        (trip_s - safe).abs() < 0.01,
        "rows {trip_s} s vs report {safe} s"
    );

    // The restarted slave ran from its join time to the end.
    let (h, rows) = csv_rows(&out.join("ptdpc/slave.csv"));
    let t = col(&h, "t_s");
    assert!(rows[0][t] >= restarted - 1e-9 && rows[rows.len() - 1][t] >= 4.5);
    let slave_json = out.join("ptdpc/processes/slave-1.json");
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(slave_json).unwrap()).unwrap();
    assert_eq!(s["incarnation"], 1);
    assert!(s["joined_at_s"].as_f64().unwrap() > 0.0);
    // The killed incarnation wrote nothing; its stale iceoryx2 node was removed.
    assert!(!out.join("ptdpc/processes/slave-0.json").exists());
    assert!(s["cleaned_dead_nodes"].as_u64().unwrap() >= 1, "{s}");
}
