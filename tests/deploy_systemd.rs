//! `telepass deploy systemd` on the RT-box preset (rt-config/rt-box.toml):
//! the units of both hosts (A: master, shim, bridge; B: slave, bridge) carry
//! what the config says (pinning, SCHED_FIFO, limits, `RemoveIPC=no`,
//! restart, ordering, result and log folders) and pass `systemd-analyze
//! verify`, run on the written files with the binary pointed at the real
//! one. systemd-analyze is required (`.ci/run` installs the `systemd`
//! package): missing, it fails the test. `verify` loads the units offline
//! and needs no running manager, so systemd not being PID 1 (CI containers,
//! this VM) is no excuse: any non-zero exit, or any line about our units, is
//! a failure. Bad input exits non-zero with one line naming it.

#![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test

use testkit::{bin, scratch, set, telepass};

use std::path::Path;
use std::process::Command;

/// rt-box.toml with the binary, result and log folders made real (in `dir`).
fn config(dir: &Path) -> std::path::PathBuf {
    let base = concat!(env!("CARGO_MANIFEST_DIR"), "/rt-config/rt-box.toml");
    let mut text = std::fs::read_to_string(base).unwrap();
    let q = |p: &Path| format!("\"{}\"", p.display());
    text = set(&text, "deploy", "binary", &q(Path::new(bin())));
    text = set(&text, "deploy", "result_dir", &q(&dir.join("var-lib")));
    text = set(&text, "deploy", "log_dir", &q(&dir.join("var-log")));
    let path = dir.join("rt-box.toml");
    std::fs::write(&path, text).unwrap();
    path
}

fn deploy(config: &Path, roles: &str, out: &Path, bridge: &[&str]) -> Vec<String> {
    let mut args = vec![
        "deploy",
        "systemd",
        "--config",
        config.to_str().unwrap(),
        "--role",
        roles,
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(bridge);
    let o = telepass(&args);
    assert!(
        o.status.success(),
        "deploy {roles}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let mut names: Vec<String> = std::fs::read_dir(out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

fn unit(out: &Path, role: &str) -> String {
    std::fs::read_to_string(out.join(format!("telepass-{role}.service"))).unwrap()
}

fn has(text: &str, line: &str) {
    assert!(
        text.lines().any(|l| l == line),
        "no line {line:?} in\n{text}"
    );
}

/// `systemd-analyze verify` on the units of one host: passes, or fails the
/// test with what it said.
fn verify(out: &Path, names: &[String]) {
    let files: Vec<_> = names.iter().map(|n| out.join(n)).collect();
    let o = Command::new("systemd-analyze")
        .arg("verify")
        .args(&files)
        // Units name each other; let them be found beside each other.
        .env("SYSTEMD_UNIT_PATH", format!("{}:", out.display()))
        .output()
        .unwrap_or_else(|e| {
            panic!(
                "systemd-analyze: {e}; it is required (Debian package `systemd`, which .ci/run \
                 installs)"
            )
        });
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    // Anything said about our units is a finding, exit status or not.
    let ours: Vec<&str> = err
        .lines()
        .filter(|l| l.contains("telepass-") || l.contains(&*out.to_string_lossy()))
        .collect();
    assert!(
        ours.is_empty(),
        "systemd-analyze verify on {names:?}:\n{}",
        ours.join("\n")
    );
    assert!(
        o.status.success(),
        "systemd-analyze verify on {names:?} exited {}: {err}",
        o.status
    );
    if !err.trim().is_empty() {
        // Said of units not ours (a system unit we are ordered after).
        eprintln!("systemd-analyze verify on {names:?} passed, and said: {err}");
    }
}

#[test]
fn units_of_both_hosts_carry_the_config_and_pass_systemd_analyze_verify() {
    let dir = scratch("deploy");
    let cfg = config(&dir);
    let (a, b) = (dir.join("host-a"), dir.join("host-b"));
    let names_a = deploy(
        &cfg,
        "master,shim,bridge",
        &a,
        &["--connect", "tcp/10.0.0.2:7447"],
    );
    let names_b = deploy(&cfg, "slave,bridge", &b, &["--listen", "tcp/10.0.0.2:7447"]);
    assert_eq!(
        names_a,
        [
            "telepass-bridge.service",
            "telepass-master.service",
            "telepass-shim.service"
        ]
    );
    assert_eq!(
        names_b,
        ["telepass-bridge.service", "telepass-slave.service"]
    );

    // The loops: the preset's cores and priorities.
    for (out, role, core, prio) in [
        (&a, "master", 3, 80),
        (&a, "shim", 2, 75),
        (&b, "slave", 2, 70),
    ] {
        let t = unit(out, role);
        has(&t, &format!("CPUAffinity={core}"));
        has(&t, "CPUSchedulingPolicy=fifo");
        has(&t, &format!("CPUSchedulingPriority={prio}"));
        has(&t, &format!("LimitRTPRIO={prio}"));
        has(&t, "LimitMEMLOCK=infinity");
        has(&t, "RemoveIPC=no");
        has(&t, "Restart=on-failure");
        has(&t, "KillSignal=SIGINT");
        let log = dir.join("var-log").join(format!("{role}.log"));
        has(&t, &format!("StandardOutput=append:{}", log.display()));
        let exec = t.lines().find(|l| l.starts_with("ExecStart=")).unwrap();
        assert!(
            exec.starts_with(&format!("ExecStart={} {role} ", bin())),
            "{exec}"
        );
        let res = dir.join("var-lib").join(role);
        assert!(
            exec.contains(&format!("--result-dir {}", res.display())),
            "{exec}"
        );
    }
    // Ordering: the sides after their host's shim and bridge; only the
    // master issues the start.
    has(
        &unit(&a, "master"),
        "After=telepass-bridge.service telepass-shim.service",
    );
    has(&unit(&b, "slave"), "After=telepass-bridge.service");
    assert!(unit(&a, "master").contains(" --start-now"));
    assert!(!unit(&b, "slave").contains("--start-now"));
    // The bridges: not real-time, on the housekeeping core, the endpoints given.
    for (out, flag) in [(&a, "--connect"), (&b, "--listen")] {
        let t = unit(out, "bridge");
        assert!(!t.contains("CPUSchedulingPolicy"), "{t}");
        has(&t, "CPUAffinity=0");
        has(&t, "Nice=-10");
        has(&t, "RemoveIPC=no");
        has(&t, "After=network-online.target");
        assert!(t.contains(&format!("{flag} tcp/10.0.0.2:7447")), "{t}");
    }

    for (out, names) in [(&a, &names_a), (&b, &names_b)] {
        verify(out, names);
    }
}

#[test]
fn bad_role_or_endpoint_is_one_line_and_a_non_zero_exit() {
    let dir = scratch("deploybad");
    let cfg = config(&dir);
    let out = dir.join("out");
    for (extra, names) in [
        (vec!["--role", "pilot"], "--role"),
        (
            vec!["--role", "bridge", "--connect", "tcp/10.0.0.2"],
            "--connect",
        ),
    ] {
        let mut args = vec![
            "deploy",
            "systemd",
            "--config",
            cfg.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ];
        args.extend(extra);
        let o = telepass(&args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{args:?} succeeded");
        assert_eq!(err.trim().lines().count(), 1, "{args:?}: {err}");
        assert!(err.contains(names), "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{err}");
    }
    assert!(!out.exists(), "nothing written on bad input");
}
