//! The three processes started by hand (no supervisor: `--start-now` on the
//! last one), and the steady-state proof: after warm-up, no allocation by our
//! code on the loop thread, none reaching the system allocator, and no minor
//! page fault, in every process.

#![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test

use testkit::*;

fn refs(v: &[String]) -> Vec<&str> {
    v.iter().map(String::as_str).collect()
}

#[test]
fn processes_by_hand_run_allocation_and_fault_free() {
    let dir = scratch("alloc");
    let config = det_config(&dir, 2.0, &[]);
    let results = dir.join("results");
    // Started by hand, no supervisor cleans up after them: the processes
    // themselves do (the last to leave) and the guard checks it on drop.
    let guard = protocol::TestNamespace::new(ns("alloc"));
    let namespace = guard.as_str().to_string();
    let args = |role: &'static str| -> Vec<String> {
        vec![
            role.into(),
            "--config".into(),
            config.to_str().unwrap().into(),
            "--pc".into(),
            "ptdpc".into(),
            "--namespace".into(),
            namespace.clone(),
            "--result-dir".into(),
            results.to_str().unwrap().into(),
        ]
    };
    let shim = spawn(&refs(&args("shim")));
    let slave = spawn(&refs(&args("slave")));
    let mut master_args = args("master");
    master_args.push("--start-now".into());
    let master = spawn(&refs(&master_args));
    for (role, child) in [("master", master), ("slave", slave), ("shim", shim)] {
        let o = wait_output(child);
        let stdout = String::from_utf8_lossy(&o.stdout);
        assert!(o.status.success(), "{role}: {stdout}");
        assert!(stdout.contains(&format!("{role}: ")), "{stdout}");
    }

    for role in ["master", "slave", "shim"] {
        let path = results.join(format!("{role}-0.json"));
        let r: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
        let cycles = r["steady_state_cycles"].as_u64().unwrap();
        let min_cycles = match role {
            "master" => 1_000,
            "slave" => 5,
            _ => 1_000,
        };
        assert!(cycles >= min_cycles, "{role}: {cycles} steady-state cycles");
        assert_eq!(r["steady_state_allocs"], 0, "{role}: {r}");
        assert_eq!(r["steady_state_system_allocs"], 0, "{role}: {r}");
        assert_eq!(r["steady_state_minor_faults"], 0, "{role}: {r}");
        assert_eq!(r["stopped_by"], "duration");
    }
    // iceoryx2's one allocation per loan is served by the pool: the master
    // loans one command per cycle plus a heartbeat every 100 ms.
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(results.join("master-0.json")).unwrap())
            .unwrap();
    let cycles = m["steady_state_cycles"].as_u64().unwrap();
    let ipc = m["steady_state_ipc_allocs"].as_u64().unwrap();
    assert!(
        ipc >= cycles && ipc <= cycles + cycles / 50 + 2,
        "{ipc} for {cycles}"
    );
    // A 2 s run at 1 kHz with the processes started by hand: every grid
    // point is either a cycle or a counted missed deadline (how many are
    // missed depends on the machine's load, so only the sum is checked).
    let total = m["loop_timing"]["cycles"].as_u64().unwrap();
    let missed = m["loop_timing"]["missed_deadlines"].as_u64().unwrap();
    assert!(
        (1998..=2000).contains(&(total + missed)),
        "{total} + {missed}"
    );
}
