//! Clean stop: after `telepass run` ends (by itself, on SIGINT, or with a
//! child killed and not restarted) no shared-memory segment and no iceoryx2
//! file of that run's namespace is left in /dev/shm or under iceoryx2's root
//! path (`/tmp/iceoryx2/`): the supervisor removes what iceoryx2 leaves
//! behind (the per-namespace management segment, dead nodes).

#![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test

use testkit::*;

use std::path::PathBuf;

use protocol::Role;

const NONE: Vec<PathBuf> = Vec::new();

#[test]
fn a_finished_run_leaves_nothing_behind() {
    let dir = scratch("clean");
    let config = det_config(&dir, 1.5, &[]);
    let out = dir.join("out");
    let namespace = ns("clean");
    assert_eq!(leftovers(&namespace), NONE);
    let watcher = Watcher::new(&namespace);
    let run = spawn_run(&config, &out, &namespace, "ptdpc");
    watcher.running(Role::Master, 100);
    // While it runs the namespace's files exist (the check can see them).
    let during = leftovers(&namespace);
    assert!(
        during.iter().any(|p| p.starts_with(protocol::SHM_DIR)),
        "{during:?}"
    );
    drop(watcher);
    let o = wait_output(run);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stdout));
    assert_eq!(leftovers(&namespace), NONE);
    assert_eq!(protocol::listed_nodes(&namespace).unwrap(), 0);
}

#[test]
fn an_interrupted_run_leaves_nothing_behind() {
    let dir = scratch("sigint");
    let config = det_config(&dir, 10.0, &[]);
    let out = dir.join("out");
    let namespace = ns("sigint");
    let watcher = Watcher::new(&namespace);
    let run = spawn_run(&config, &out, &namespace, "ptdpc");
    watcher.running(Role::Master, 300);
    drop(watcher);
    signal(run.id(), libc::SIGINT);
    let o = wait_output(run);
    assert_eq!(
        o.status.code(),
        Some(130),
        "{}",
        String::from_utf8_lossy(&o.stdout)
    );
    let r = report(&out);
    assert_eq!(r["runs"][0]["interrupted"], true);
    assert_eq!(leftovers(&namespace), NONE);
}

#[test]
fn a_killed_child_that_is_not_restarted_leaves_nothing_behind() {
    let dir = scratch("norestart");
    let config = det_config(&dir, 2.0, &[("runtime", "restart", "\"never\"")]);
    let out = dir.join("out");
    let namespace = ns("norestart");
    let watcher = Watcher::new(&namespace);
    let run = spawn_run(&config, &out, &namespace, "ptdpc");
    let slave = watcher.running(Role::Slave, 2);
    signal(slave.pid, libc::SIGKILL);
    drop(watcher);
    let o = wait_output(run);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stdout));
    let r = report(&out);
    let faults = r["faults"].as_array().unwrap();
    assert_eq!(faults.len(), 1, "{faults:?}");
    assert!(faults[0]["restarted_at_s"].is_null());
    // The dead slave's node and ports went with the end-of-run cleanup.
    assert_eq!(leftovers(&namespace), NONE);
}
