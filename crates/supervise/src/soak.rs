//! `telepass soak`: the three processes at full rate through the lossy,
//! jittered link for a long time, under the ordinary supervisor (with
//! restarts off: a death is a broken invariant). While it runs, a monitor
//! thread reads the processes' live snapshots every interval, writes a
//! partial `soak.json` (`"complete": false`) and reports progress. At the end
//! every sample is accounted for at every hop by sequence number
//! ([`crate::accounting`]) and the final `soak.json` is written.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use config::Experiment;
use ptdpc::PcMode;
use serde_json::{Value, json};

use protocol::{Hop, Role};
use record::files::{read_json, result_path, snapshot_path, write_json_atomic};
use record::result::{ProcessResult, StopReason};
use record::seqfile::{Direction, LinkSeq, SeqFile};
use record::seqmap::{SeqDump, SeqSet};

use crate::accounting::{self, HopAccount};
use crate::error::period_ns;
use crate::{ModeRun, SuperviseError, SupervisorOpts};
use teleop::Scenario;

/// Samples sent in the last `max delay + this` of the run are in flight at
/// the stop: the receivers' poll periods, the slave's step and the stop
/// itself, with room to spare.
pub const IN_FLIGHT_MARGIN_S: f64 = 1.0;
/// Default allowed growth of each process's resident set over the steady
/// state: far below what a leak of one small block per 1 kHz cycle makes in
/// a minute (≈ 4 MiB), far above the writer thread's buffers settling.
pub const RSS_TOLERANCE_KIB: u64 = 4096;

const ROLES: [Role; 3] = [Role::Master, Role::Slave, Role::Shim];

/// How to run a soak.
#[derive(Debug, Clone)]
pub struct SoakOpts {
    /// The `telepass` binary for the children.
    pub exe: PathBuf,
    /// The experiment file, given to every child.
    pub config: PathBuf,
    pub namespace: String,
    pub duration_s: f64,
    /// Progress and partial `soak.json` every this many seconds.
    pub interval_s: f64,
    pub out: PathBuf,
    pub pc: PcMode,
    pub rss_tolerance_kib: u64,
    /// Record the soak into this MCAP file.
    pub record: Option<PathBuf>,
}

/// The final summary and its verdict.
#[derive(Debug, Clone)]
pub struct SoakOutcome {
    pub summary: Value,
    pub invariants_held: bool,
    pub interrupted: bool,
}

/// Runs the soak; the children write their live snapshots and interval
/// histograms every `interval_s`. `progress` is called from the monitor
/// thread with each partial summary.
pub fn run(
    exp: &Experiment,
    opts: &SoakOpts,
    progress: &(dyn Fn(&Value) + Sync),
) -> Result<SoakOutcome, SuperviseError> {
    struct Soak<'a> {
        exp: &'a Experiment,
        opts: &'a SoakOpts,
        progress: &'a (dyn Fn(&Value) + Sync),
    }
    impl teleop::ScenarioFn for Soak<'_> {
        type Output = Result<SoakOutcome, SuperviseError>;
        fn call<S: Scenario>(self) -> Self::Output {
            run_as::<S>(self.exp, self.opts, self.progress)
        }
    }
    teleop::dispatch(
        exp.scenario,
        Soak {
            exp,
            opts,
            progress,
        },
    )
}

fn run_as<S: Scenario>(
    exp: &Experiment,
    opts: &SoakOpts,
    progress: &(dyn Fn(&Value) + Sync),
) -> Result<SoakOutcome, SuperviseError> {
    let dir = opts.out.join("processes");
    std::fs::create_dir_all(&dir).map_err(|e| SuperviseError::io(&dir, e))?;
    let soak_json = opts.out.join("soak.json");
    // A previous soak's files must not pass for this one's.
    let _ = std::fs::remove_file(&soak_json);
    for role in ROLES {
        let _ = std::fs::remove_file(snapshot_path(&dir, role));
    }
    for stale in crate::recordings::process_recordings(std::slice::from_ref(&dir)) {
        let _ = std::fs::remove_file(stale);
    }
    let exp = exp
        .with_overrides(&[
            ("runtime.restart".into(), "never".into()),
            (
                "experiment.duration_s".into(),
                format!("{}", opts.duration_s),
            ),
        ])
        .map_err(|e| SuperviseError::Config(e.to_string()))?;
    let sup = SupervisorOpts {
        exe: opts.exe.clone(),
        config: Some(opts.config.clone()),
        namespace: opts.namespace.clone(),
        duration_s: opts.duration_s,
        live_interval_s: Some(opts.interval_s),
        record: opts.record.is_some(),
    };
    let began = Instant::now();
    let done = AtomicBool::new(false);
    let runs = std::thread::scope(|s| {
        let monitor = s.spawn(|| monitor(opts, &dir, &soak_json, began, &done, progress));
        let r = crate::supervisor::run::<S>(&exp, &sup, &[opts.pc], &|_| dir.clone());
        done.store(true, Ordering::Release);
        monitor.thread().unpark();
        let _ = monitor.join();
        r
    })?;
    let Some(run) = runs.into_iter().next() else {
        return Err(SuperviseError::Interrupted);
    };
    let (mut summary, held, interrupted) =
        final_summary(&exp, opts, &run, &dir, began.elapsed().as_secs_f64())?;
    if let Some(out) = &opts.record {
        let rep = crate::recordings::merge_run_recordings(std::slice::from_ref(&dir), out)?;
        summary["recording"] = serde_json::json!({
            "path": out,
            "messages": rep.messages,
            "damaged_inputs": rep.inputs.iter().filter(|i| i.damage.is_some()).count(),
        });
    }
    write_json_atomic(&soak_json, &summary)?;
    Ok(SoakOutcome {
        summary,
        invariants_held: held,
        interrupted,
    })
}

fn monitor(
    opts: &SoakOpts,
    dir: &Path,
    soak_json: &Path,
    began: Instant,
    done: &AtomicBool,
    progress: &(dyn Fn(&Value) + Sync),
) {
    let interval = Duration::from_secs_f64(opts.interval_s.max(0.1));
    let mut k = 1u32;
    loop {
        let next = interval * k;
        loop {
            if done.load(Ordering::Acquire) {
                return;
            }
            let el = began.elapsed();
            if el >= next {
                break;
            }
            std::thread::park_timeout(next - el);
        }
        k += 1;
        let snaps: BTreeMap<&str, Value> = ROLES
            .iter()
            .filter_map(|r| Some((r.name(), read_json(&snapshot_path(dir, *r)).ok()?)))
            .collect();
        let partial = partial_summary(opts, &snaps, began.elapsed().as_secs_f64());
        if let Err(e) = write_json_atomic(soak_json, &partial) {
            eprintln!("soak: warning: {e}");
        }
        progress(&partial);
    }
}

fn counter(snaps: &BTreeMap<&str, Value>, role: &str, name: &str) -> u64 {
    snaps
        .get(role)
        .and_then(|s| s["counters"][name].as_u64())
        .unwrap_or(0)
}

/// `soak.json` while the soak runs, from the processes' live counters. The
/// per-sequence verdict needs the final sets; until then each hop shows its
/// counters and an estimate of the unexplained loss (snapshots of different
/// processes are taken at slightly different instants).
pub fn partial_summary(opts: &SoakOpts, snaps: &BTreeMap<&str, Value>, elapsed_s: f64) -> Value {
    let c = |role: &str, name: &str| counter(snaps, role, name);
    let hop = |sent: u64, delivered: u64, model: u64, in_flight: u64, rx: (&str, &str)| {
        let est = sent as i64 - delivered as i64 - model as i64 - in_flight as i64;
        json!({
            "sent": sent,
            "delivered": delivered,
            "dropped_by_model": model,
            "in_flight": in_flight,
            "unexplained_loss": Value::Null,
            "unexplained_loss_estimate": est,
            "duplicates": c(rx.0, &format!("{}_duplicates", rx.1)),
            "reordered": c(rx.0, &format!("{}_reordered", rx.1)),
        })
    };
    let hops = json!({
        "master_to_shim": hop(
            c("master", "master_to_shim_sent"),
            c("shim", "master_to_shim_received"),
            0,
            0,
            ("shim", "master_to_shim"),
        ),
        "shim_to_slave": hop(
            c("shim", "forward_offered"),
            c("slave", "shim_to_slave_received"),
            c("shim", "forward_lost"),
            c("shim", "forward_in_flight"),
            ("slave", "shim_to_slave"),
        ),
        "slave_to_shim": hop(
            c("slave", "slave_to_shim_sent"),
            c("shim", "slave_to_shim_received"),
            0,
            0,
            ("shim", "slave_to_shim"),
        ),
        "shim_to_master": hop(
            c("shim", "backward_offered"),
            c("master", "shim_to_master_received"),
            c("shim", "backward_lost"),
            c("shim", "backward_in_flight"),
            ("master", "shim_to_master"),
        ),
    });
    let per = |f: &dyn Fn(&Value) -> Value| -> Value {
        ROLES
            .iter()
            .map(|r| {
                (
                    r.name().to_string(),
                    snaps.get(r.name()).map_or(Value::Null, f),
                )
            })
            .collect::<serde_json::Map<_, _>>()
            .into()
    };
    let mut violations = Vec::new();
    for r in ROLES.map(Role::name) {
        match snaps.get(r).and_then(|s| s["t_s"].as_f64()) {
            None if elapsed_s > 3.0 * opts.interval_s + 10.0 => {
                violations.push(format!("{r}: no live snapshot"));
            }
            Some(t) if t + 3.0 * opts.interval_s + 10.0 < elapsed_s => {
                violations.push(format!("{r}: snapshot stale since {t:.1} s (died?)"));
            }
            _ => {}
        }
        if let Some(s) = snaps.get(r)
            && let (Some(a), Some(b)) = (s["rss_kib_start"].as_u64(), s["rss_kib"].as_u64())
            && b > a + opts.rss_tolerance_kib
        {
            violations.push(format!("{r}: resident set grew {} KiB", b - a));
        }
    }
    for (name, h) in hops.as_object().into_iter().flatten() {
        if h["duplicates"].as_u64().unwrap_or(0) > 0 {
            violations.push(format!("{name}: duplicates"));
        }
    }
    json!({
        "complete": false,
        "invariants_held": violations.is_empty(),
        "violations": violations,
        "note": "partial: counters while running; the per-sequence verdict is in the final soak.json",
        "elapsed_s": elapsed_s,
        "duration_s": opts.duration_s,
        "pc": opts.pc.name(),
        "namespace": opts.namespace,
        "hops": hops,
        "run_t_s": per(&|s| s["t_s"].clone()),
        "cycles": per(&|s| s["counters"]["cycles"].clone()),
        "missed_deadlines": per(&|s| s["counters"]["missed_deadlines"].clone()),
        "rejected": per(&|s| s["counters"]["rejected"].clone()),
        "rss_kib_start": per(&|s| s["rss_kib_start"].clone()),
        "rss_kib_end": per(&|s| s["rss_kib"].clone()),
        "rt_minor_faults": per(&|s| s["rt_minor_faults"].clone()),
        "timing_us": per(&|s| s["hists_us"].clone()),
    })
}

fn hop_json(a: &HopAccount, extra: Value) -> Value {
    let mut v = serde_json::to_value(a).unwrap_or_default();
    if let (Value::Object(o), Value::Object(e)) = (&mut v, extra) {
        o.extend(e);
    }
    v
}

fn empty() -> SeqDump {
    SeqDump::default()
}

/// The per-sequence verdict and the final `soak.json`:
/// (summary, invariants held, interrupted).
pub fn final_summary<S: Scenario>(
    exp: &Experiment,
    opts: &SoakOpts,
    run: &ModeRun<S>,
    dir: &Path,
    elapsed_s: f64,
) -> Result<(Value, bool, bool), SuperviseError> {
    let mut violations: Vec<String> = Vec::new();
    let mut seqs: BTreeMap<&str, SeqFile> = BTreeMap::new();
    for role in ROLES {
        match read_json::<SeqFile>(&result_path(dir, role, 0, "seq.json")) {
            Ok(f) => {
                seqs.insert(role.name(), f);
            }
            Err(e) => violations.push(format!("{role}: no sequence accounting ({e})")),
        }
    }
    for f in &run.faults {
        violations.push(format!("{} died at {:.3} s: {}", f.process, f.at_s, f.exit));
    }
    let procs: BTreeMap<&str, &ProcessResult> = ROLES
        .iter()
        .filter_map(|r| {
            run.processes
                .iter()
                .find(|p| p.role == *r && p.incarnation == 0)
                .map(|p| (r.name(), p))
        })
        .collect();
    let interrupted =
        run.interrupted || procs.values().any(|p| p.stopped_by != StopReason::Duration);
    // The run's stop as the processes saw it (earlier than planned when
    // interrupted): samples sent in the last delay window before it are in
    // flight.
    let stop_s = procs
        .values()
        .map(|p| p.last_step_t_s)
        .fold(opts.duration_s, f64::min);
    let fwd_period_s = period_ns(exp.master_hz)? as f64 * 1e-9;
    let bwd_period_s = period_ns(exp.slave_hz)? as f64 * 1e-9;
    let fwd_window_s = accounting::max_delay_s(&exp.link_forward) + IN_FLIGHT_MARGIN_S;
    let bwd_window_s = accounting::max_delay_s(&exp.link_backward) + IN_FLIGHT_MARGIN_S;
    let fwd_cut = accounting::cut_seq(stop_s + fwd_period_s, fwd_period_s, fwd_window_s);
    let bwd_cut = accounting::cut_seq(stop_s + bwd_period_s, bwd_period_s, bwd_window_s);

    let e = empty();
    let (unknown_f, unknown_b) = (
        LinkSeq::unknown(Direction::Forward),
        LinkSeq::unknown(Direction::Backward),
    );
    let get = |role: &str| seqs.get(role);
    let tx = |role: &str, hop: Hop| get(role).and_then(|f| f.tx(hop)).unwrap_or(&e);
    let rx = |role: &str, hop: Hop| get(role).and_then(|f| f.rx(hop)).unwrap_or(&e);
    let link = |d: Direction| {
        let unknown = match d {
            Direction::Forward => &unknown_f,
            Direction::Backward => &unknown_b,
        };
        get("shim").and_then(|f| f.link(d)).unwrap_or(unknown)
    };

    let ipc = accounting::ipc_hop;
    // Through the link: `sent` as given, delivered at the far receiver.
    let through = |sent: &SeqSet, l: &LinkSeq, fwd: &SeqDump, recv: &SeqDump, cut: u64| {
        let a = accounting::link_hop(sent, l, fwd, recv, cut);
        let extra = json!({
            "forwarded_by_shim": fwd.count,
            "overflow": l.overflow.len(),
            "reorder_policy": l.reorder.name(),
        });
        (a, extra)
    };
    let (lf, lb) = (link(Direction::Forward), link(Direction::Backward));
    let m2s = ipc(
        tx("master", Hop::MasterToShim),
        rx("shim", Hop::MasterToShim),
        fwd_cut,
    );
    let s2m_ipc = ipc(
        tx("slave", Hop::SlaveToShim),
        rx("shim", Hop::SlaveToShim),
        bwd_cut,
    );
    let fwd_out = tx("shim", Hop::ShimToSlave);
    let bwd_out = tx("shim", Hop::ShimToMaster);
    let (sh2sl, x1) = through(
        &lf.offered,
        lf,
        fwd_out,
        rx("slave", Hop::ShimToSlave),
        fwd_cut,
    );
    let (sh2m, x2) = through(
        &lb.offered,
        lb,
        bwd_out,
        rx("master", Hop::ShimToMaster),
        bwd_cut,
    );
    let (e2e_f, x3) = through(
        &tx("master", Hop::MasterToShim).set,
        lf,
        fwd_out,
        rx("slave", Hop::ShimToSlave),
        fwd_cut,
    );
    let (e2e_b, x4) = through(
        &tx("slave", Hop::SlaveToShim).set,
        lb,
        bwd_out,
        rx("master", Hop::ShimToMaster),
        bwd_cut,
    );
    let rejected = |role: &str, hop: Hop| -> u64 {
        procs
            .get(role)
            .and_then(|p| p.rx.iter().find(|r| r.hop == hop))
            .map_or(0, |r| r.rejected)
    };
    let with_rej = |v: Value, n: u64| -> Value {
        let mut v = v;
        if let Value::Object(o) = &mut v {
            o.insert("rejected_by_receiver".into(), n.into());
        }
        v
    };
    let hops = [
        (
            "master_to_shim",
            &m2s,
            json!({}),
            rejected("shim", Hop::MasterToShim),
        ),
        (
            "shim_to_slave",
            &sh2sl,
            x1,
            rejected("slave", Hop::ShimToSlave),
        ),
        (
            "slave_to_shim",
            &s2m_ipc,
            json!({}),
            rejected("shim", Hop::SlaveToShim),
        ),
        (
            "shim_to_master",
            &sh2m,
            x2,
            rejected("master", Hop::ShimToMaster),
        ),
    ];
    let mut hops_json = serde_json::Map::new();
    for (name, a, extra, rej) in hops {
        if !a.held {
            violations.push(format!("{name}: {}", broken(a)));
        }
        hops_json.insert(name.into(), with_rej(hop_json(a, extra), rej));
    }
    for (name, a) in [
        ("end_to_end.forward", &e2e_f),
        ("end_to_end.backward", &e2e_b),
    ] {
        if !a.held {
            violations.push(format!("{name}: {}", broken(a)));
        }
    }

    // Memory: each process's resident set over the steady state.
    let mut rss_start = serde_json::Map::new();
    let mut rss_end = serde_json::Map::new();
    let mut growth = serde_json::Map::new();
    let (mut max_start, mut max_end) = (0u64, 0u64);
    for role in ROLES.map(Role::name) {
        let live = get(role).and_then(|f| f.live.as_ref());
        let (a, b) = (
            live.and_then(|l| l.rss_kib_start),
            live.and_then(|l| l.rss_kib_end),
        );
        rss_start.insert(role.into(), a.into());
        rss_end.insert(role.into(), b.into());
        match (a, b) {
            (Some(a), Some(b)) => {
                max_start = max_start.max(a);
                max_end = max_end.max(b);
                let g = b as i64 - a as i64;
                growth.insert(role.into(), g.into());
                if g > opts.rss_tolerance_kib as i64 {
                    violations.push(format!(
                        "{role}: resident set grew {g} KiB (tolerance {} KiB)",
                        opts.rss_tolerance_kib
                    ));
                }
            }
            _ => {
                if get(role).is_some() {
                    violations.push(format!("{role}: resident set not measured"));
                }
                growth.insert(role.into(), Value::Null);
            }
        }
    }
    rss_start.insert("max".into(), max_start.into());
    rss_end.insert("max".into(), max_end.into());

    let per = |f: &dyn Fn(&ProcessResult) -> Value| -> serde_json::Map<String, Value> {
        ROLES
            .iter()
            .map(|r| {
                (
                    r.name().to_string(),
                    procs.get(r.name()).map_or(Value::Null, |p| f(p)),
                )
            })
            .collect()
    };
    let mut faults = per(&|p| p.steady_state_minor_faults.into());
    let max_faults = procs
        .values()
        .filter_map(|p| p.steady_state_minor_faults)
        .max();
    faults.insert("max".into(), max_faults.into());
    let mut missed = per(&|p| p.loop_timing.missed_deadlines.into());
    let total_missed: u64 = procs.values().map(|p| p.loop_timing.missed_deadlines).sum();
    missed.insert("total".into(), total_missed.into());

    let held = violations.is_empty();
    let summary = json!({
        "complete": true,
        "invariants_held": held,
        "violations": violations,
        "interrupted": interrupted,
        "duration_s": opts.duration_s,
        "stopped_at_s": stop_s,
        "elapsed_s": elapsed_s,
        "pc": opts.pc.name(),
        "namespace": opts.namespace,
        "config": opts.config.display().to_string(),
        "interval_s": opts.interval_s,
        "in_flight_window_s": {"forward": fwd_window_s, "backward": bwd_window_s},
        "hops": hops_json,
        "end_to_end": {
            "forward": hop_json(&e2e_f, x3),
            "backward": hop_json(&e2e_b, x4),
        },
        "rss_kib_start": rss_start,
        "rss_kib_end": rss_end,
        "rss_growth_kib": growth,
        "rss_tolerance_kib": opts.rss_tolerance_kib,
        "minor_faults_steady_state": faults,
        "missed_deadlines": missed,
        "cycles": per(&|p| p.loop_timing.cycles.into()),
        "steady_state_allocs": per(&|p| p.steady_state_allocs.into()),
        "steady_state_system_allocs": per(&|p| p.steady_state_system_allocs.into()),
        "rejected": per(&|p| p.rx.iter().map(|r| r.rejected).sum::<u64>().into()),
        "timing": run.timing,
        "faults": serde_json::to_value(&run.faults).unwrap_or_default(),
        "files": {
            "processes": dir.display().to_string(),
            "hlog": ROLES.iter().map(|r| format!("{}-0.hlog", r.name())).collect::<Vec<_>>(),
        },
    });
    Ok((summary, held, interrupted))
}

fn broken(a: &HopAccount) -> String {
    let mut what = Vec::new();
    if a.unexplained_loss > 0 {
        what.push(format!("{} unexplained loss", a.unexplained_loss));
    }
    if a.phantom > 0 {
        what.push(format!("{} phantom", a.phantom));
    }
    if a.duplicates > 0 {
        what.push(format!("{} duplicates", a.duplicates));
    }
    if a.unrecorded > 0 {
        what.push(format!("{} unrecorded seqs", a.unrecorded));
    }
    if a.reordered > 0 && !a.reorder_allowed {
        what.push(format!("{} reordered (policy forbids)", a.reordered));
    }
    what.join(", ")
}

/// One progress line from a partial summary.
pub fn progress_line(v: &Value) -> String {
    let f = |x: &Value| x.as_f64().unwrap_or(0.0);
    let u = |x: &Value| x.as_u64().unwrap_or(0);
    let (el, dur) = (f(&v["elapsed_s"]), f(&v["duration_s"]));
    let rss = |r: &str| {
        v["rss_kib_end"][r]
            .as_u64()
            .map_or("-".to_string(), |k| format!("{:.1}", k as f64 / 1024.0))
    };
    let rejected: u64 = ROLES.iter().map(|r| u(&v["rejected"][r.name()])).sum();
    let missed: u64 = ROLES
        .iter()
        .map(|r| u(&v["missed_deadlines"][r.name()]))
        .sum();
    format!(
        "[{el:>7.0} s / {dur:.0} s, {:>6.0} s left] cycles m {} s {} sh {} | missed {missed} | RSS MiB m {} s {} sh {} | rejected {rejected} | {}",
        (dur - el).max(0.0),
        u(&v["cycles"]["master"]),
        u(&v["cycles"]["slave"]),
        u(&v["cycles"]["shim"]),
        rss("master"),
        rss("slave"),
        rss("shim"),
        if v["invariants_held"] == Value::Bool(true) {
            "ok so far"
        } else {
            "INVARIANT BROKEN"
        }
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn opts() -> SoakOpts {
        SoakOpts {
            exe: "telepass".into(),
            config: "soak.toml".into(),
            namespace: "ns".into(),
            duration_s: 60.0,
            interval_s: 10.0,
            out: "out".into(),
            pc: PcMode::Ptdpc,
            rss_tolerance_kib: RSS_TOLERANCE_KIB,
            record: None,
        }
    }

    #[test]
    fn partial_summary_flags_duplicates_and_growth() {
        let snap = |counters: Value, rss0: u64, rss: u64| json!({"t_s": 19.0, "counters": counters, "rss_kib_start": rss0, "rss_kib": rss});
        let mut snaps = BTreeMap::new();
        snaps.insert(
            "master",
            snap(
                json!({"cycles": 20000, "master_to_shim_sent": 20000}),
                9000,
                9100,
            ),
        );
        snaps.insert(
            "slave",
            snap(json!({"shim_to_slave_received": 18000}), 8000, 8000),
        );
        snaps.insert(
            "shim",
            snap(
                json!({"master_to_shim_received": 20000, "forward_offered": 20000,
                       "forward_lost": 1200, "forward_in_flight": 800}),
                7000,
                7000,
            ),
        );
        let v = partial_summary(&opts(), &snaps, 20.0);
        assert_eq!(v["complete"], false);
        assert_eq!(v["invariants_held"], true, "{v}");
        assert_eq!(v["hops"]["shim_to_slave"]["dropped_by_model"], 1200);
        assert_eq!(v["hops"]["shim_to_slave"]["unexplained_loss_estimate"], 0);
        assert!(progress_line(&v).contains("ok so far"));

        snaps.insert(
            "slave",
            snap(
                json!({"shim_to_slave_received": 18000, "shim_to_slave_duplicates": 2}),
                8000,
                8000 + RSS_TOLERANCE_KIB + 1,
            ),
        );
        let v = partial_summary(&opts(), &snaps, 20.0);
        assert_eq!(v["invariants_held"], false);
        assert_eq!(v["violations"].as_array().unwrap().len(), 2, "{v}");
        assert!(progress_line(&v).contains("BROKEN"));
    }
}
