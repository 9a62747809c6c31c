//! kill -9 of the slave, the shim and the master at a chosen point of the
//! run's timeline, each followed by the supervisor's restart. Each test
//! proves from report.json and the survivors' telemetry that
//! - the death is reported (signal 9) and the process restarted;
//! - each survivor entered its safe state within its watchdog's bound after
//!   the kill and left it after the restart (`faults[].safe_states`);
//! - the restarted process cleaned the dead node's iceoryx2 resources and
//!   was not blocked by them;
//! - a killed side keeps its telemetry: the rows it streamed up to the last
//!   flush before the kill are in its CSV and in the run's merged rows;
//! - nothing of the namespace is left in /dev/shm or iceoryx2's root path.
//!
//! The kill moments of the slave and the shim are chosen so the outage must
//! trip the watchdog whatever the restart latency (a restart is ≈ 0.2 s
//! here); the master's outage is its restart gap itself, so which slave
//! steps must trip is judged from the master's sequence numbers. The
//! reasoning is given in each test.

#![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test

use testkit::*;

use std::path::{Path, PathBuf};

use protocol::Role;
use serde_json::Value;

const MASTER_DT_S: f64 = 1e-3;
/// Supervisor poll (2 ms), the kernel's teardown of the killed process's
/// locked memory, and scheduling slack on a 2-core box running the three
/// tests of this file at once (each with three SCHED_FIFO processes); seen
/// here up to 24 ms from the kill to the supervisor's reap.
const SLACK_S: f64 = 0.04;

struct Killed {
    _dir: Scratch,
    out: PathBuf,
    fault: Value,
    report: Value,
    namespace: String,
}

/// Runs `telepass run` (ptdpc, 5 s) with `overrides`, kills `role` at
/// `kill_at_s` on the run's timeline, and returns the single fault entry.
fn run_and_kill(
    name: &str,
    role: Role,
    kill_at_s: f64,
    overrides: &[(&str, &str, &str)],
) -> Killed {
    let dir = scratch(name);
    let config = det_config(&dir, 5.0, overrides);
    let out = dir.join("out");
    let namespace = ns(name);
    let watcher = Watcher::new(&namespace);
    // The slave's kill is recorded too: the killed incarnation's recording
    // ends at its last complete chunk, and the run's merged recording still
    // replays exactly. (Only there: recording every sample at 1 kHz makes
    // each writer busier, and the other kills measure what a writer flushed.)
    let recording = dir.join("run.mcap");
    let record = role == Role::Slave;
    let record_args = ["--record", recording.to_str().unwrap()];
    let run = spawn_run_with(
        &config,
        &out,
        &namespace,
        "ptdpc",
        if record { &record_args[..] } else { &[] },
    );
    let start_at = start_at_ns(watcher.node(), &namespace);
    let victim = watcher.running(role, 1);
    sleep_until_mono(start_at + (kill_at_s * 1e9) as u64);
    signal(victim.pid, libc::SIGKILL);
    // The restarted incarnation is a new pid, running on the common grid.
    let back = watcher.wait_for(role, std::time::Duration::from_secs(10), |st| {
        st.pid != victim.pid
            && matches!(
                protocol::ProcState::from_wire(st.state),
                Some(protocol::ProcState::Running | protocol::ProcState::SafeState)
            )
    });
    assert_ne!(back.pid, victim.pid);
    // Causal bounds, not wall-clock ones: the supervisor can only notice
    // the death after the signal and before the new incarnation reports.
    let seen_back_s = rt::now_ns().saturating_sub(start_at) as f64 * 1e-9;
    drop(watcher); // our node must not keep the namespace alive
    let o = wait_output(run);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{stdout}");
    let role_name = role.name();
    if record {
        assert!(
            stdout.contains(&format!("{role_name}-0.mcap kept")),
            "the killed process's recording is not reported as cut short:\n{stdout}"
        );
        let replay = telepass(&["replay", recording.to_str().unwrap()]);
        let verdict = String::from_utf8_lossy(&replay.stdout);
        assert!(
            replay.status.success() && verdict.starts_with("replay matches: "),
            "{verdict}{}",
            String::from_utf8_lossy(&replay.stderr)
        );
    }

    let report = report(&out);
    let faults = report["faults"].as_array().unwrap();
    assert_eq!(faults.len(), 1, "{faults:?}");
    let fault = faults[0].clone();
    assert_eq!(fault["process"], role_name);
    assert_eq!(fault["exit"], "signal 9 (SIGKILL)");
    let at_s = fault["at_s"].as_f64().unwrap();
    assert!(
        (kill_at_s..seen_back_s).contains(&at_s),
        "at_s {at_s}, killed at {kill_at_s}, new incarnation seen at {seen_back_s}"
    );
    let restarted = fault["restarted_at_s"].as_f64().unwrap();
    assert!(
        restarted > at_s && restarted < at_s + 2.0,
        "restarted {restarted}"
    );
    // The new incarnation ran to the end, after removing the dead node.
    let p: Value = serde_json::from_str(
        &std::fs::read_to_string(out.join(format!("ptdpc/processes/{role_name}-1.json"))).unwrap(),
    )
    .unwrap();
    assert_eq!(p["stopped_by"], "duration", "{p}");
    assert!(p["cleaned_dead_nodes"].as_u64().unwrap() >= 1, "{p}");
    assert!(
        !out.join(format!("ptdpc/processes/{role_name}-0.json"))
            .exists()
    );
    assert_eq!(leftovers(&namespace), Vec::<PathBuf>::new());
    if role != Role::Shim {
        check_rows_kept(&out, role, kill_at_s, restarted, &fault);
    }
    Killed {
        _dir: dir,
        out,
        fault,
        report,
        namespace,
    }
}

/// `output.flush_interval_s` of the deterministic preset: rows leave the
/// loop's ring for the CSV this often.
const FLUSH_S: f64 = 0.05;

/// A kill -9 loses at most the rows of the last flush interval (plus one
/// step of the side, and the writer's own wake-up): the killed incarnation's
/// CSV runs up to shortly before the kill, the restarted one's from its
/// join, and the run's merged rows hold both.
fn check_rows_kept(out: &Path, role: Role, kill_at_s: f64, restarted_s: f64, fault: &Value) {
    let step_s = if role == Role::Master {
        MASTER_DT_S
    } else {
        0.2
    };
    let name = role.name();
    let (h, rows) = csv_rows(&out.join(format!("ptdpc/processes/{name}-0.csv")));
    let t = col(&h, "t_s");
    let last = rows
        .last()
        .map(|r| r[t])
        .expect("the killed side kept no rows");
    assert_eq!(rows[0][t], 0.0, "{name}: rows from the start");
    let lost_s = kill_at_s - last;
    assert!(
        (0.0..=FLUSH_S + step_s + SLACK_S).contains(&lost_s),
        "{name}: last kept row at {last} s, killed at {kill_at_s} s"
    );
    assert_eq!(
        fault["rows_kept"].as_u64(),
        Some(rows.len() as u64),
        "{fault}"
    );
    assert!((fault["last_row_t_s"].as_f64().unwrap() - last).abs() < 1e-12);
    let (_, after) = csv_rows(&out.join(format!("ptdpc/processes/{name}-1.csv")));
    assert!(
        (after[0][t] - restarted_s).abs() < 1e-9,
        "{name}: rejoined at {}",
        after[0][t]
    );
    // The run's telemetry: both incarnations, in time order, the outage a gap.
    let (_, merged) = csv_rows(&out.join(format!("ptdpc/{name}.csv")));
    assert_eq!(merged.len(), rows.len() + after.len());
    assert!(merged.windows(2).all(|w| w[1][t] > w[0][t]));
    eprintln!(
        "{name}: killed at {kill_at_s:.3} s, rows kept to {last:.3} s ({:.0} ms lost)",
        lost_s * 1e3
    );
}

/// The fault's safe-state entry for `side`, checked against the telemetry:
/// entered within `bound_s` of the kill, left by `cleared_by_s`; and
/// nothing tripped before the fault.
fn check_safe_state(k: &Killed, side: &str, bound_s: f64, cleared_by_s: f64) -> f64 {
    let dur = check_fault_safe_state(k, side, bound_s, cleared_by_s);
    let at_s = k.fault["at_s"].as_f64().unwrap();
    let spans = watchdog_spans(&k.out.join(format!("ptdpc/{side}.csv")));
    assert!(spans.iter().all(|(f, _)| *f >= at_s), "{spans:?}");
    dur
}

/// As [`check_safe_state`], for a test that judges trips before the fault
/// itself.
fn check_fault_safe_state(k: &Killed, side: &str, bound_s: f64, cleared_by_s: f64) -> f64 {
    let entries = k.fault["safe_states"].as_array().unwrap();
    let s = entries
        .iter()
        .find(|s| s["side"] == side)
        .unwrap_or_else(|| panic!("no {side} safe state in {}", k.fault));
    let from = s["from_s"].as_f64().unwrap();
    let to = s["to_s"].as_f64().expect("safe state never cleared");
    let dur = s["duration_s"].as_f64().unwrap();
    let after = s["after_fault_s"].as_f64().unwrap();
    assert!(
        after > 0.0 && after <= bound_s,
        "{side} entered its safe state {after} s after the kill (bound {bound_s})"
    );
    assert!(
        to <= cleared_by_s,
        "{side} cleared at {to}, later than {cleared_by_s}"
    );
    assert!(dur > 0.0 && (dur - (to - from)).abs() < 1e-9, "{s}");

    // The same stretch in the side's own telemetry CSV.
    let spans = watchdog_spans(&k.out.join(format!("ptdpc/{side}.csv")));
    let span = spans
        .iter()
        .find(|(f, _)| (*f - from).abs() < 1e-9)
        .unwrap_or_else(|| panic!("{side} CSV spans {spans:?} lack {from}"));
    assert!(
        span.1.is_some_and(|t| (t - to).abs() < 1e-9),
        "{side} CSV spans {spans:?}"
    );
    // The report's per-run list holds it too.
    let listed = k.report["runs"][0]["timing"]["safe_states"][side]
        .as_array()
        .unwrap();
    assert!(
        listed.iter().any(|l| l["from_s"] == s["from_s"]),
        "{listed:?}"
    );
    eprintln!(
        "{}: {side} safe state {from:.3}..{to:.3} s = {dur:.3} s, entered {after:.3} s after the kill",
        k.namespace
    );
    dur
}

/// After the master's watchdog tripped, the held feedback (`f_mc`, before
/// the passivity controller) fades linearly to exactly zero over
/// `ramp_s` (no new feedback arrives, so `f_mc` is the last sample times the
/// watchdog's factor) and stays at zero until the watchdog clears.
fn check_force_ramped_out(out: &Path, from: f64, to: f64, ramp_s: f64) {
    let (h, rows) = csv_rows(&out.join("ptdpc/master.csv"));
    let (t, f_mc) = (col(&h, "t_s"), col(&h, "f_mc"));
    let first = rows
        .iter()
        .position(|r| (r[t] - from).abs() < 1e-9)
        .unwrap();
    let held = rows[first - 1][f_mc];
    assert!(held.abs() > 1e-6, "no feedback force to ramp out");
    let mut n = 0;
    for r in rows[first..].iter().take_while(|r| r[t] < to - 1e-9) {
        n += 1;
        // By time, not by row: a skipped cycle (overrun) steps the ramp by
        // its whole dt.
        let ramped_s = r[t] - from + MASTER_DT_S;
        let factor = (1.0 - ramped_s / ramp_s).max(0.0);
        let want = held * factor;
        assert!(
            (r[f_mc] - want).abs() <= 1e-6 * held.abs(),
            "at {}: f_mc {} instead of {want}",
            r[t],
            r[f_mc]
        );
        if ramped_s >= ramp_s + 1e-6 {
            assert_eq!(r[f_mc], 0.0, "feedback not ramped out at {}", r[t]);
        }
    }
    assert!(n > 0);
}

#[test]
fn killed_slave_is_restarted_and_the_master_watchdog_trips_and_clears() {
    // Feedback leaves the slave at each 0.2 s step and reaches the master
    // 0.1 s later. Killed at 1.19 s (before its 1.2 s step), the slave's last
    // feedback is heard at 1.1 s and the restarted slave cannot publish
    // before 1.4 s, so the master hears nothing for ≥ 0.4 s > 0.3 s.
    let timeout_s = 0.3;
    let k = run_and_kill(
        "kslave",
        Role::Slave,
        1.19,
        &[("runtime", "feedback_timeout_s", "0.3")],
    );
    let restarted = k.fault["restarted_at_s"].as_f64().unwrap();
    // Bound: feedback still in the link (0.1 s) + the watchdog timeout.
    let bound = 0.1 + timeout_s + MASTER_DT_S + SLACK_S;
    // Clears on the restarted slave's first feedback (+ the link delay).
    let dur = check_safe_state(&k, "master", bound, restarted + 0.1 + SLACK_S);
    let s = &k.fault["safe_states"][0];
    check_force_ramped_out(
        &k.out,
        s["from_s"].as_f64().unwrap(),
        s["to_s"].as_f64().unwrap(),
        0.2,
    );
    assert!((k.fault["safe_state_s"].as_f64().unwrap() - dur).abs() < 1e-9);
    assert_eq!(k.fault["safe_states"].as_array().unwrap().len(), 1);
}

#[test]
fn killed_shim_is_restarted_and_both_watchdogs_trip_and_clear() {
    // A dead shim loses what it held in its delay lines. Forward delay
    // 0.25 s, backward 0.2 s, killed at 1.19 s:
    // - slave (steps every 0.2 s, command timeout 0.15 s): commands stop
    //   arriving at 1.19 s and cannot resume before 1.19 + 0.25 s, so its
    //   1.4 s step has none (age 0.2 s > 0.15 s) and trips;
    // - master (feedback timeout 0.3 s): the feedback due at 1.2 s dies with
    //   the shim, the last heard one arrived at 1.0 s; the next one needs a
    //   slave step after the restart (≥ 1.2 s) + 0.2 s, so ≥ 0.4 s of silence.
    let k = run_and_kill(
        "kshim",
        Role::Shim,
        1.19,
        &[
            ("runtime", "feedback_timeout_s", "0.3"),
            ("runtime", "command_timeout_s", "0.15"),
            ("link.forward", "delay_s", "0.25"),
            ("link.backward", "delay_s", "0.2"),
        ],
    );
    let at_s = k.fault["at_s"].as_f64().unwrap();
    let restarted = k.fault["restarted_at_s"].as_f64().unwrap();
    // The shim's in-flight samples are lost: the bound is the timeout alone
    // (plus the reader's sampling: 1 ms master, one 0.2 s step for the slave).
    check_safe_state(
        &k,
        "master",
        0.3 + MASTER_DT_S + SLACK_S,
        restarted + 0.2 + 0.2 + SLACK_S,
    );
    check_safe_state(
        &k,
        "slave",
        0.15 + 0.2 + SLACK_S,
        restarted + 0.25 + 0.2 + SLACK_S,
    );
    assert!(at_s < restarted);
    let s = &k.fault["safe_states"][0];
    assert_eq!(s["side"], "master");
    check_force_ramped_out(
        &k.out,
        s["from_s"].as_f64().unwrap(),
        s["to_s"].as_f64().unwrap(),
        0.2,
    );
}

/// `deterministic.toml`'s `realtime.poll_offset_us`: the slave's steps
/// fall this long after the master's deadlines.
const POLL_OFFSET_S: f64 = 500e-6;

/// The slave steps (index j, due at j·`slave_dt_s` + the poll offset on the
/// run's clock) that surely, and that possibly, drained no command since
/// the step before: judged from the sequence numbers the shim received from
/// the master (seq s is the master's step s − 1, sent 1 ms apart; the kill
/// is a gap in them, and so is each deadline a master missed) and the run's
/// own timing maxima (how late after its step a command is sent, how late
/// the shim releases it, how long the slave takes to drain it, how late the
/// slave wakes). A step with nothing heard before it cannot trip, so a step
/// is surely without a command only after the first command surely arrived.
fn steps_without_commands(k: &Killed, delay_s: f64, slave_dt_s: f64) -> (Vec<u64>, Vec<u64>) {
    let path = k.out.join("ptdpc/processes/shim-0.seq.json");
    let seqs: results::seqfile::SeqFile =
        serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    let set = &seqs.rx(protocol::Hop::MasterToShim).unwrap().set;
    let received: Vec<u64> = set.iter().collect();
    let t = &k.report["runs"][0]["timing"];
    let max_s = |v: &Value| v["max"].as_f64().unwrap() * 1e-6 * 1.001; // 0.1 % histograms
    let sent_late = max_s(&t["master"]["wakeup_latency_us"]) + max_s(&t["master"]["exec_time_us"]);
    let released_late = max_s(&t["shim"]["forward"]["delay_error_us"]);
    let drained_late = max_s(&t["hops"]["shim_to_slave"]["latency_us"]);
    let woke_late = max_s(&t["slave"]["wakeup_latency_us"]);
    // When seq s reaches the slave, and when step j wakes: (earliest, latest).
    let drained = |s: u64| {
        let sent = (s - 1) as f64 * MASTER_DT_S;
        (
            sent + delay_s,
            sent + sent_late + delay_s + released_late + drained_late,
        )
    };
    let woke = |j: u64| {
        let due = j as f64 * slave_dt_s + POLL_OFFSET_S;
        (due, due + woke_late)
    };
    let first = drained(received[0]).1;
    let (mut sure, mut possible) = (Vec::new(), Vec::new());
    for j in 1..(5.0 / slave_dt_s).round() as u64 {
        let (before, now) = (woke(j - 1), woke(j));
        // Drained in (wake j − 1, wake j]: maybe, surely.
        let maybe = |&s: &u64| {
            let (lo, hi) = drained(s);
            hi > before.0 && lo <= now.1
        };
        let surely = |&s: &u64| {
            let (lo, hi) = drained(s);
            lo > before.1 && hi <= now.0
        };
        if first <= before.0 && !received.iter().any(maybe) {
            sure.push(j);
        }
        if !received.iter().any(surely) {
            possible.push(j);
        }
    }
    eprintln!(
        "{}: master seqs received {:?}; slave steps surely without a command {sure:?}, \
         possibly {possible:?}",
        k.namespace, set.ranges
    );
    (sure, possible)
}

#[test]
fn killed_master_is_restarted_and_the_slave_watchdog_trips_and_clears() {
    // The shim keeps delivering the commands already in the link, so the
    // slave's outage is the master's restart gap, shifted by the 0.1 s
    // delay (0.09-0.2 s measured here). With the slave at 50 Hz and a
    // 0.015 s command timeout, a step that drained no command since the
    // previous one (its newest is then ≥ 0.02 s old) trips, and the first
    // step with one clears it (recovery_samples = 1). Which steps those are
    // follows from the master's sequence numbers, not from a minimum
    // restart time.
    let slave_dt_s = 0.02;
    let k = run_and_kill(
        "kmaster",
        Role::Master,
        1.5,
        &[
            ("rates", "slave_hz", "50.0"),
            ("runtime", "command_timeout_s", "0.015"),
        ],
    );
    let (sure, possible) = steps_without_commands(&k, 0.1, slave_dt_s);
    let (h, rows) = csv_rows(&k.out.join("ptdpc/slave.csv"));
    let (t, wd, age) = (
        col(&h, "t_s"),
        col(&h, "watchdog"),
        col(&h, "command_age_s"),
    );
    // Each row is its own cause: tripped exactly when its newest command is
    // older than the timeout (−1: none yet, nothing to hold).
    for r in &rows {
        assert_eq!(
            r[wd] != 0.0,
            r[age] > 0.015,
            "slave at {} s: watchdog {} with a command {} s old",
            r[t],
            r[wd],
            r[age]
        );
    }
    // And the ages follow from the master's sequence numbers: every step
    // the slave ran (a late slave skips steps) that surely drained no
    // command tripped, and only steps that possibly drained none did.
    let step = |r: &Vec<f64>| (r[t] / slave_dt_s).round() as u64;
    let ran: Vec<u64> = rows.iter().map(step).collect();
    let tripped: Vec<u64> = rows.iter().filter(|r| r[wd] != 0.0).map(step).collect();
    assert!(
        sure.iter()
            .filter(|j| ran.contains(j))
            .all(|j| tripped.contains(j))
            && tripped.iter().all(|j| possible.contains(j)),
        "slave tripped at steps {tripped:?}; surely without a command {sure:?}, possibly \
         {possible:?}"
    );
    match possible.last() {
        Some(&last) if !tripped.is_empty() => {
            // The report's entry is the same stretch, over by the first
            // step after the last that could lack a command. (A master
            // that missed deadlines before the kill may have tripped the
            // slave then too: judged above, by its sequence numbers.)
            let at_s = k.fault["at_s"].as_f64().unwrap();
            let last_s = last as f64 * slave_dt_s;
            check_fault_safe_state(
                &k,
                "slave",
                last_s - at_s + 1e-9,
                last_s + slave_dt_s + 1e-9,
            );
        }
        _ => {
            // A restart faster than a slave period: no step lacked a command.
            assert!(
                !k.fault["safe_states"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .any(|s| s["side"] == "slave"),
                "{}",
                k.fault
            );
            eprintln!(
                "{}: the restart left no slave step without a command",
                k.namespace
            );
        }
    }
    // The restarted master takes up the sequence where the grid is: the
    // shim's validator saw no backwards or duplicate command.
    let hop = &k.report["runs"][0]["timing"]["hops"]["master_to_shim"];
    assert_eq!(hop["rejected"], 0, "{hop}");
}
