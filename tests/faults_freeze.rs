//! SIGSTOP/SIGCONT of the shim: a frozen link, not a dead process. The
//! master's feedback watchdog trips within its timeout, clears once the shim
//! runs again, and the supervisor restarts nothing.

#![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test

use testkit::*;

use std::time::Duration;

use protocol::{ProcState, Role};

#[test]
fn frozen_shim_trips_the_master_watchdog_which_clears_after_sigcont() {
    let dir = scratch("freeze");
    let timeout_s = 0.3;
    let config = det_config(&dir, 4.0, &[("runtime", "feedback_timeout_s", "0.3")]);
    let out = dir.join("out");
    let namespace = ns("freeze");
    let watcher = Watcher::new(&namespace);
    let run = spawn_run(&config, &out, &namespace, "ptdpc");
    let start_at = start_at_ns(watcher.node(), &namespace);
    let shim = watcher.running(Role::Shim, 1);
    // Feedback reaches the master at 0.1 + k·0.2 s; freezing at 1.29 s holds
    // the one due at 1.3 s, so the master last heard feedback at 1.1 s.
    let freeze_s = 1.29;
    sleep_until_mono(start_at + (freeze_s * 1e9) as u64);
    signal(shim.pid, libc::SIGSTOP);
    // Synchronise on the master's own report of its safe state.
    let safe = watcher.wait_for(Role::Master, Duration::from_secs(5), |st| {
        ProcState::from_wire(st.state) == Some(ProcState::SafeState)
    });
    let thawed_ns = now_ns();
    signal(shim.pid, libc::SIGCONT);
    let thawed_s = (thawed_ns - start_at) as f64 * 1e-9;
    watcher.wait_for(Role::Master, Duration::from_secs(5), |st| {
        ProcState::from_wire(st.state) == Some(ProcState::Running) && st.t_ns > thawed_ns
    });
    drop(watcher);
    let o = wait_output(run);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stdout));
    assert!(safe.t_ns > start_at + (freeze_s * 1e9) as u64);

    let r = report(&out);
    // Stopped is not dead: no fault, no second shim.
    assert_eq!(r["faults"].as_array().unwrap().len(), 0, "{}", r["faults"]);
    assert!(out.join("ptdpc/processes/shim-0.json").exists());
    assert!(!out.join("ptdpc/processes/shim-1.json").exists());

    let spans = watchdog_spans(&out.join("ptdpc/master.csv"));
    assert_eq!(spans.len(), 1, "{spans:?}");
    let (from, to) = spans[0];
    let to = to.expect("master watchdog never cleared");
    // Tripped within the timeout of the freeze (last feedback ≤ freeze).
    assert!(
        from > freeze_s && from <= freeze_s + timeout_s + 0.002,
        "tripped at {from}"
    );
    // Cleared after the thaw, by the backlog or fresh feedback.
    assert!(
        to > thawed_s - 0.01 && to < thawed_s + 0.5,
        "cleared at {to}, thawed {thawed_s}"
    );
    let listed = &r["runs"][0]["timing"]["safe_states"]["master"];
    assert_eq!(listed.as_array().unwrap().len(), 1, "{listed}");
    let dur = listed[0]["duration_s"].as_f64().unwrap();
    assert!((dur - (to - from)).abs() < 1e-9, "{listed}");
    eprintln!(
        "frozen link: master safe state {from:.3}..{to:.3} s = {dur:.3} s (thawed at {thawed_s:.3} s)"
    );
    assert_eq!(leftovers(&namespace), Vec::<std::path::PathBuf>::new());
}
