//! kill -9 of the slave, the shim and the master at a chosen point of the
//! run's timeline, each followed by the supervisor's restart. Each test
//! proves from report.json and the survivors' telemetry that
//! - the death is reported (signal 9) and the process restarted;
//! - each survivor entered its safe state within its watchdog's bound after
//!   the kill and left it after the restart (`faults[].safe_states`);
//! - the restarted process cleaned the dead node's iceoryx2 resources and
//!   was not blocked by them;
//! - a killed side keeps its telemetry: every row its CSV held on disk when
//!   the kill was sent is still there, none is from after the kill, and the
//!   run's merged rows hold them and the restarted incarnation's;
//! - nothing of the namespace is left in /dev/shm or iceoryx2's root path.
//!
//! Every bound is a cause, not a wall-clock window: the moment the kill was
//! sent, the stamp of the restarted incarnation's first heartbeat, and the
//! sequence numbers each survivor received (seq s is its sender's step
//! s − 1, so it was sent at or after that step's deadline, and the shim
//! releases it no earlier than one link delay later). A survivor must enter
//! its safe state at its first step past the timeout of the newest sample
//! sent before the kill, and leave it on a sample sent after the restart.
//! The master's outage is its restart gap itself, so which slave steps must
//! trip is judged from the master's sequence numbers alone. The reasoning is
//! given in each test.

#![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test

use testkit::*;

use std::path::{Path, PathBuf};

use protocol::Role;
use serde_json::Value;

const MASTER_DT_S: f64 = 1e-3;
/// Tolerance of times read back from CSV and JSON (printed decimals).
const EPS_S: f64 = 1e-6;

struct Killed {
    _dir: Scratch,
    out: PathBuf,
    fault: Value,
    report: Value,
    namespace: String,
    /// On the run's timeline: the kill was sent after this.
    kill_at_s: f64,
}

/// The complete rows a CSV holds on disk now: how many, and the last one's
/// `t_s` (none while the file is missing or has no row yet).
fn rows_on_disk(path: &Path) -> (usize, Option<f64>) {
    let Ok(text) = std::fs::read_to_string(path) else {
        return (0, None);
    };
    // A row is complete once its newline is written; the header is the first line.
    let complete = &text[..text.rfind('\n').map_or(0, |i| i + 1)];
    let mut lines = complete.lines();
    let t = lines
        .next()
        .and_then(|h| h.split(',').position(|c| c == "t_s"));
    let rows: Vec<&str> = lines.collect();
    let last = t
        .zip(rows.last())
        .and_then(|(t, r)| r.split(',').nth(t)?.parse().ok());
    (rows.len(), last)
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
    let on_run_s = |t_ns: u64| (t_ns as f64 - start_at as f64) * 1e-9;
    let victim = watcher.running(role, 1);
    let role_name = role.name();
    // While it runs, `telepass run` writes into `<out>.partial-<its pid>`.
    let csv0 = dir
        .join(format!("out.partial-{}", run.id()))
        .join(format!("ptdpc/processes/{role_name}-0.csv"));
    sleep_until_mono(start_at + (kill_at_s * 1e9) as u64);
    // What the victim's writer had streamed when the kill went out.
    let streamed = rows_on_disk(&csv0);
    signal(victim.pid, libc::SIGKILL);
    // Returned from kill(2): the victim runs no step after this.
    let killed_s = on_run_s(rt::now_ns());
    // The restarted incarnation is a new pid, running on the common grid.
    let back = watcher.wait_for(role, std::time::Duration::from_secs(10), |st| {
        st.pid != victim.pid
            && matches!(
                protocol::ProcState::from_wire(st.state),
                Some(protocol::ProcState::Running | protocol::ProcState::SafeState)
            )
    });
    assert_ne!(back.pid, victim.pid);
    // Stamped by the new incarnation once it ran its loop.
    let back_s = on_run_s(back.t_ns);
    drop(watcher); // our node must not keep the namespace alive
    let o = wait_output(run);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{stdout}");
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
    // The supervisor can only notice the death after the signal, restart
    // the process after that, and the new incarnation joins the grid before
    // it reports running.
    let at_s = fault["at_s"].as_f64().unwrap();
    let restarted = fault["restarted_at_s"].as_f64().unwrap();
    assert!(
        kill_at_s < at_s && at_s < restarted && restarted <= back_s + EPS_S,
        "killed after {kill_at_s} s, death noticed at {at_s} s, restarted at {restarted} s, \
         the new incarnation's first running heartbeat stamped {back_s} s"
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
        check_rows_kept(&out, role, streamed, killed_s, restarted, &fault);
    }
    Killed {
        _dir: dir,
        out,
        fault,
        report,
        namespace,
        kill_at_s,
    }
}

/// A kill -9 loses only what the writer had not yet streamed: the writer
/// streamed while the loop ran, every row the killed incarnation's CSV held
/// on disk when the kill was sent (`streamed`: how many, the last `t_s`) is
/// still in it, rows run from the
/// start without a step twice, none is from after the kill (`killed_s`),
/// the restarted incarnation's CSV starts at its join, and the run's merged
/// rows hold both.
fn check_rows_kept(
    out: &Path,
    role: Role,
    streamed: (usize, Option<f64>),
    killed_s: f64,
    restarted_s: f64,
    fault: &Value,
) {
    let name = role.name();
    let (n_streamed, last_streamed) = streamed;
    // The writer streamed while the loop ran: a row after the first step's
    // was on disk when the kill came.
    let last_streamed = last_streamed.filter(|t| *t > 0.0).unwrap_or_else(|| {
        panic!(
            "{name}: the writer had streamed {n_streamed} row(s) (to {last_streamed:?} s) \
             when the kill came"
        )
    });
    let (h, rows) = csv_rows(&out.join(format!("ptdpc/processes/{name}-0.csv")));
    let t = col(&h, "t_s");
    let last = rows
        .last()
        .map(|r| r[t])
        .expect("the killed side kept no rows");
    assert_eq!(rows[0][t], 0.0, "{name}: rows from the start");
    assert!(
        rows.windows(2).all(|w| w[1][t] > w[0][t]),
        "{name}: rows out of order"
    );
    assert!(
        rows.len() >= n_streamed && (rows[n_streamed - 1][t] - last_streamed).abs() < EPS_S,
        "{name}: {n_streamed} rows (to {last_streamed} s) were on disk at the kill, \
         {} kept (to {last} s)",
        rows.len()
    );
    assert!(
        last <= killed_s,
        "{name}: a row at {last} s, after the kill at {killed_s} s"
    );
    let lost_s = killed_s - last;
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
        "{name}: killed at {killed_s:.3} s, rows on disk then to {last_streamed:.3} s, kept to \
         {last:.3} s ({:.0} ms lost)",
        lost_s * 1e3
    );
}

/// Where a kill cut a hop, in the sequence numbers a survivor received on
/// it: the newest sent before the kill and the first after that, each
/// given by its send deadline on the run's clock.
#[derive(Debug, Clone, Copy)]
struct Gap {
    last_sent_s: f64,
    next_sent_s: f64,
    /// The link's delay on the hop: nothing arrives sooner after its send.
    delay_s: f64,
}

/// The [`Gap`] `receiver` saw on `hop` (its `seq.json`), whose sender
/// steps every `sender_dt_s` from `phase_s` (seq s at step s − 1).
fn gap(k: &Killed, receiver: Role, hop: protocol::Hop, sender: (f64, f64), delay_s: f64) -> Gap {
    let (sender_dt_s, phase_s) = sender;
    let path = k
        .out
        .join(format!("ptdpc/processes/{}-0.seq.json", receiver.name()));
    let seqs: results::seqfile::SeqFile =
        serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    let set = &seqs.rx(hop).unwrap().set;
    let sent_s = |s: u64| (s - 1) as f64 * sender_dt_s + phase_s;
    let last = set
        .iter()
        .filter(|&s| sent_s(s) < k.kill_at_s)
        .max()
        .unwrap_or_else(|| panic!("{receiver}: nothing on {hop} before the kill"));
    let next = set
        .iter()
        .filter(|&s| s > last)
        .min()
        .unwrap_or_else(|| panic!("{receiver}: nothing on {hop} after seq {last}"));
    eprintln!(
        "{}: {receiver} received on {hop} {:?}: seq {last} the last before the kill, {next} the next",
        k.namespace, set.ranges
    );
    Gap {
        last_sent_s: sent_s(last),
        next_sent_s: sent_s(next),
        delay_s,
    }
}

/// The fault's safe-state entry for `side` caused by `gap`, checked against
/// the side's telemetry (its `age_col` and `timeout_s`): it trips at its
/// first step past the timeout (the step before was within it), counted
/// from a sample no older than the last sent before the kill and older
/// than the first sent after it; it clears on a sample sent after the gap;
/// and nothing tripped before the kill. A gap no longer than the timeout
/// (a restart quicker than the sender's step) must not trip at all: then
/// None. The safe state's duration otherwise.
fn check_safe_state(
    k: &Killed,
    side: &str,
    age_col: &str,
    timeout_s: f64,
    gap: Gap,
) -> Option<f64> {
    let csv = k.out.join(format!("ptdpc/{side}.csv"));
    let spans = watchdog_spans(&csv);
    assert!(
        spans.iter().all(|(f, _)| *f > k.kill_at_s),
        "{side} safe before the kill at {}: {spans:?}",
        k.kill_at_s
    );
    if gap.next_sent_s - gap.last_sent_s <= timeout_s {
        assert!(
            spans.is_empty(),
            "{side} safe with no sample missing for longer than its timeout: {gap:?}, {spans:?}"
        );
        eprintln!("{}: the restart left {side} no gap to trip on", k.namespace);
        return None;
    }
    let (from, to, dur) = fault_safe_state(k, side);
    let (h, rows) = csv_rows(&csv);
    let (t, age) = (col(&h, "t_s"), col(&h, age_col));
    let at = |when: f64| {
        rows.iter()
            .position(|r| (r[t] - when).abs() < EPS_S)
            .unwrap_or_else(|| panic!("{side}: no row at {when}"))
    };
    let (i, j) = (at(from), at(to));
    let (age_in, age_before) = (rows[i][age], rows[i - 1][age]);
    assert!(
        age_in > timeout_s && age_before <= timeout_s + EPS_S,
        "{side} safe at {from:.3} s with the newest sample {age_in:.3} s old \
         ({age_before:.3} s a step before), timeout {timeout_s} s"
    );
    let heard = from - age_in;
    let (arrived_last, arrived_next) =
        (gap.last_sent_s + gap.delay_s, gap.next_sent_s + gap.delay_s);
    assert!(
        heard >= arrived_last - EPS_S && heard < arrived_next,
        "{side} safe at {from:.3} s counting from a sample heard at {heard:.3} s; the last sent \
         before the kill could arrive from {arrived_last:.3} s, the next from {arrived_next:.3} s"
    );
    let cleared_on = to - rows[j][age];
    assert!(
        cleared_on >= arrived_next - EPS_S,
        "{side} cleared at {to:.3} s on a sample heard at {cleared_on:.3} s, before the first \
         sent after the gap could arrive ({arrived_next:.3} s)"
    );
    eprintln!(
        "{}: {side} last heard {heard:.3} s, safe {from:.3}..{to:.3} s (cleared on a sample \
         heard at {cleared_on:.3} s; the gap's samples arrive from {arrived_last:.3} and \
         {arrived_next:.3} s)",
        k.namespace
    );
    Some(dur)
}

/// The fault's safe-state entry for `side`: `(from_s, to_s, duration_s)`,
/// the same stretch in the side's CSV and in the report's per-run list, its
/// `after_fault_s` counted from the fault's `at_s`, entered after the kill.
fn fault_safe_state(k: &Killed, side: &str) -> (f64, f64, f64) {
    let entries = k.fault["safe_states"].as_array().unwrap();
    let s = entries
        .iter()
        .find(|s| s["side"] == side)
        .unwrap_or_else(|| panic!("no {side} safe state in {}", k.fault));
    let from = s["from_s"].as_f64().unwrap();
    let to = s["to_s"].as_f64().expect("safe state never cleared");
    let dur = s["duration_s"].as_f64().unwrap();
    let after = s["after_fault_s"].as_f64().unwrap();
    let at_s = k.fault["at_s"].as_f64().unwrap();
    assert!(
        from > k.kill_at_s && (after - (from - at_s)).abs() < 1e-9,
        "{side} safe from {from} s ({after} s after the fault at {at_s} s), killed after {} s",
        k.kill_at_s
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
        "{}: {side} safe state {from:.3}..{to:.3} s = {dur:.3} s, entered {after:.3} s after the \
         death was noticed",
        k.namespace
    );
    (from, to, dur)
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
    // feedback is heard at 1.1 s; a restarted slave that misses its 1.2 s
    // step too leaves the master ≥ 0.4 s > 0.3 s without feedback (one that
    // made it leaves no gap: judged from the sequence numbers).
    let k = run_and_kill(
        "kslave",
        Role::Slave,
        1.19,
        &[("runtime", "feedback_timeout_s", "0.3")],
    );
    // The master's feedback comes from the slave's 5 Hz steps (0.5 ms
    // after its own grid) through the shim's 0.1 s.
    let g = gap(
        &k,
        Role::Master,
        protocol::Hop::ShimToMaster,
        (0.2, POLL_OFFSET_S),
        0.1,
    );
    let Some(dur) = check_safe_state(&k, "master", "feedback_age_s", 0.3, g) else {
        return;
    };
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
    // The shim's in-flight samples are lost: each side counts its timeout
    // from the last sample that got through before the kill, and clears on
    // one sent after it.
    let feedback = gap(
        &k,
        Role::Master,
        protocol::Hop::ShimToMaster,
        (0.2, POLL_OFFSET_S),
        0.2,
    );
    check_safe_state(&k, "master", "feedback_age_s", 0.3, feedback)
        .expect("the feedback held by the dead shim is a gap longer than the timeout");
    let commands = gap(
        &k,
        Role::Slave,
        protocol::Hop::ShimToSlave,
        (MASTER_DT_S, 0.0),
        0.25,
    );
    check_safe_state(&k, "slave", "command_age_s", 0.15, commands)
        .expect("the commands held by the dead shim are a gap longer than the timeout");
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
            let last_s = last as f64 * slave_dt_s;
            let (from, to, _) = fault_safe_state(&k, "slave");
            assert!(
                from <= last_s + 1e-9 && to <= last_s + slave_dt_s + 1e-9,
                "slave safe {from}..{to} s, the last step possibly without a command at {last_s} s"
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
