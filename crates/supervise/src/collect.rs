//! After a mode's run: read what every process wrote (its result, and the
//! rows it streamed, also for an incarnation killed before it could write a
//! result), merge the incarnations of a restarted process, compute the
//! scenario's metrics from the rows with the simulator's accumulator, and
//! build the `timing` section. Generic over the scenario: its rows are read
//! as its own row types.

use std::path::Path;

use config::Experiment;
use protocol::{Hop, Role};
use ptdpc::PcMode;
use results::files::{read_json, result_path};
use results::result::{LinkRecord, ProcessResult};
use rt::Percentiles;
use serde::Serialize;
use serde_json::{Value, json};
use telemetry::hist::HistDump;
use telemetry::hops::{HopRx, Rejects};
use teleop::{Row, Scenario, Vehicle};

use crate::SuperviseError;
use crate::error::period_ns;
use crate::safe_state::{SafeState, safe_state_s, safe_state_spans};

/// One entry of `faults` in report.json.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Fault {
    pub pc: PcMode,
    pub process: Role,
    /// Incarnation that failed (0 = first start).
    pub incarnation: u32,
    /// When the supervisor saw it exit, s after the run's start.
    pub at_s: f64,
    /// "exit code N" or "signal N (NAME)".
    pub exit: String,
    /// Run time of the restarted process's first step; `None`: not restarted.
    pub restarted_at_s: Option<f64>,
    /// How long the surviving side(s) held their safe state (watchdog column).
    pub safe_state_s: f64,
    /// Each survivor's safe state after this fault.
    pub safe_states: Vec<SafeState>,
    /// Rows the killed incarnation streamed before it died (its CSV), and
    /// the run time of the last one: what a crash kept.
    pub rows_kept: Option<u64>,
    pub last_row_t_s: Option<f64>,
}

/// Everything one mode's real-time run of scenario `S` produced.
#[derive(Debug, Clone)]
pub struct ModeRun<S: Scenario = Vehicle> {
    pub mode: PcMode,
    pub master: Vec<S::MasterRow>,
    pub slave: Vec<S::SlaveRow>,
    pub metrics: S::Metrics,
    /// `runs[i].timing` in report.json.
    pub timing: Value,
    /// Same shape as the simulator's `link` section.
    pub link: Value,
    pub faults: Vec<Fault>,
    pub processes: Vec<ProcessResult>,
    /// Named percentile rows for the printed tables.
    pub tables: Vec<(String, Percentiles)>,
    pub simulated_s: f64,
    pub wall_s: f64,
    pub interrupted: bool,
}

/// Rows of one incarnation's CSV, and what reading it found.
struct RowsRead<R> {
    rows: Vec<R>,
    torn: bool,
}

fn read_rows<R: Row>(path: &Path) -> Result<Option<RowsRead<R>>, SuperviseError> {
    if !path.exists() {
        return Ok(None);
    }
    let r = results::csv::read_rows::<R, R>(path)?;
    Ok(Some(RowsRead {
        rows: r.rows,
        torn: r.torn_last_line,
    }))
}

pub(crate) fn collect<S: Scenario>(
    exp: &Experiment,
    mode: PcMode,
    dir: &Path,
    incarnations: &[(Role, u32)],
    mut faults: Vec<Fault>,
    interrupted: bool,
    wall_s: f64,
) -> Result<ModeRun<S>, SuperviseError> {
    let mut processes = Vec::new();
    let mut master = Vec::new();
    let mut slave = Vec::new();
    // (role, incarnation) → (rows kept, last row time) for the fault entries.
    let mut kept: Vec<(Role, u32, u64, Option<f64>)> = Vec::new();
    for (role, last) in incarnations {
        for inc in 0..=*last {
            let path = result_path(dir, *role, inc, "json");
            // A result is written last: without it the incarnation was
            // killed (the crash is in `faults`), but the rows it streamed
            // until then are in its CSV.
            let result: Option<ProcessResult> = if path.exists() {
                Some(read_json(&path)?)
            } else {
                None
            };
            let csv = result_path(dir, *role, inc, "csv");
            let (n, last_t) = match role {
                Role::Master => match read_rows::<S::MasterRow>(&csv)? {
                    Some(r) => {
                        let info = (r.rows.len() as u64, r.rows.last().map(Row::t_s));
                        if r.torn && result.is_some() {
                            eprintln!("run: {}: torn last line dropped", csv.display());
                        }
                        master.extend(r.rows);
                        info
                    }
                    None => (0, None),
                },
                Role::Slave => match read_rows::<S::SlaveRow>(&csv)? {
                    Some(r) => {
                        let info = (r.rows.len() as u64, r.rows.last().map(Row::t_s));
                        slave.extend(r.rows);
                        info
                    }
                    None => (0, None),
                },
                _ => (0, None),
            };
            kept.push((*role, inc, n, last_t));
            if let Some(r) = result {
                processes.push(r);
            }
        }
    }
    master.sort_by(|a, b| a.t_s().total_cmp(&b.t_s()));
    slave.sort_by(|a, b| a.t_s().total_cmp(&b.t_s()));

    let master_dt = period_ns(exp.master_hz)? as f64 * 1e-9;
    let slave_dt = period_ns(exp.slave_hz)? as f64 * 1e-9;
    let mut acc = S::accumulator(exp);
    teleop::feed(&mut acc, &master, master_dt, &slave, slave_dt);

    for f in faults.iter_mut() {
        f.restarted_at_s = processes
            .iter()
            .find(|p| p.role == f.process && p.incarnation == f.incarnation + 1)
            .map(|p| p.joined_at_s);
        if let Some((_, _, n, t)) = kept
            .iter()
            .find(|(r, i, _, _)| *r == f.process && *i == f.incarnation)
            && matches!(f.process, Role::Master | Role::Slave)
        {
            f.rows_kept = Some(*n);
            f.last_row_t_s = *t;
        }
        let m = safe_state_s(
            master.iter().map(|r| (r.t_s(), r.watchdog())),
            f.at_s,
            master_dt,
        );
        let s = safe_state_s(
            slave.iter().map(|r| (r.t_s(), r.watchdog())),
            f.at_s,
            slave_dt,
        );
        f.safe_state_s = match f.process {
            Role::Slave => m,
            Role::Master => s,
            _ => m.max(s),
        };
    }

    let by_role = |role: Role| -> Vec<&ProcessResult> {
        processes.iter().filter(|p| p.role == role).collect()
    };
    let (m, s, sh) = (
        by_role(Role::Master),
        by_role(Role::Slave),
        by_role(Role::Shim),
    );
    let mut tables = Vec::new();
    let timing = json!({
        "master": loop_json(&m, "master", &mut tables)?,
        "slave": loop_json(&s, "slave", &mut tables)?,
        "shim": shim_json(&sh, &mut tables)?,
        "hops": hops_json(&m, &s, &sh, &mut tables)?,
        "e2e": {
            "command_us": pct_json(&merge(s.iter().filter_map(|p| p.e2e.as_ref()))?, "e2e command (master send → slave use)", &mut tables),
            "feedback_us": pct_json(&merge(m.iter().filter_map(|p| p.e2e.as_ref()))?, "e2e feedback (slave send → master use)", &mut tables),
            // On the master's clock alone: valid across hosts without clock sync.
            "round_trip_us": pct_json(&merge(m.iter().filter_map(|p| p.round_trip.as_ref()))?, "round trip (master's clock, slave hold removed)", &mut tables),
        },
        "steady_state": {
            "master": steady_json(&m),
            "slave": steady_json(&s),
            "shim": steady_json(&sh),
        },
    });
    let link = link_json(&sh, &m, &s);
    let simulated_s = processes
        .first()
        .map_or(0.0, |r| r.duration_ns as f64 * 1e-9);
    let mut run = ModeRun {
        mode,
        master,
        slave,
        metrics: teleop::Accumulate::finish(&acc),
        timing,
        link,
        faults,
        processes,
        tables,
        simulated_s,
        wall_s,
        interrupted,
    };
    annotate_safe_states(&mut run, master_dt, slave_dt);
    Ok(run)
}

fn merge<'a>(parts: impl Iterator<Item = &'a HistDump>) -> Result<HistDump, SuperviseError> {
    let v: Vec<&HistDump> = parts.collect();
    Ok(HistDump::merge(&v)?.unwrap_or_default())
}

fn pct_json(d: &HistDump, label: &str, tables: &mut Vec<(String, Percentiles)>) -> Value {
    tables.push((label.to_string(), d.percentiles_us));
    let p = &d.percentiles_us;
    json!({
        "p50": p.p50, "p90": p.p90, "p99": p.p99, "p999": p.p999, "p9999": p.p9999,
        "max": p.max, "min": p.min, "mean": p.mean, "count": p.count,
        "saturated": d.saturated,
    })
}

fn loop_json(
    procs: &[&ProcessResult],
    role: &str,
    tables: &mut Vec<(String, Percentiles)>,
) -> Result<Value, SuperviseError> {
    let cycles: u64 = procs.iter().map(|p| p.loop_timing.cycles).sum();
    let missed: u64 = procs.iter().map(|p| p.loop_timing.missed_deadlines).sum();
    let span_s: f64 = procs
        .iter()
        .map(|p| {
            p.loop_timing
                .last_wake_ns
                .saturating_sub(p.loop_timing.first_wake_ns) as f64
                * 1e-9
        })
        .sum();
    let intervals: u64 = procs
        .iter()
        .map(|p| p.loop_timing.cycles.saturating_sub(1))
        .sum();
    let rate_hz = if span_s > 0.0 {
        intervals as f64 / span_s
    } else {
        0.0
    };
    let wake = merge(procs.iter().map(|p| &p.loop_timing.wakeup_latency))?;
    let exec = merge(procs.iter().map(|p| &p.loop_timing.exec_time))?;
    let period = merge(procs.iter().map(|p| &p.loop_timing.period))?;
    Ok(json!({
        "cycles": cycles,
        "missed_deadlines": missed,
        "rate_hz": rate_hz,
        "incarnations": procs.len(),
        "wakeup_latency_us": pct_json(&wake, &format!("{role} wake-up latency"), tables),
        "exec_time_us": pct_json(&exec, &format!("{role} execution time"), tables),
        "period_us": pct_json(&period, &format!("{role} period"), tables),
    }))
}

fn shim_json(
    procs: &[&ProcessResult],
    tables: &mut Vec<(String, Percentiles)>,
) -> Result<Value, SuperviseError> {
    let mut v = loop_json(procs, "shim", tables)?;
    let recs: Vec<_> = procs.iter().filter_map(|p| p.shim.as_ref()).collect();
    let both = merge(
        recs.iter()
            .flat_map(|r| [&r.delay_error_forward, &r.delay_error_backward]),
    )?;
    let fwd = merge(recs.iter().map(|r| &r.delay_error_forward))?;
    let bwd = merge(recs.iter().map(|r| &r.delay_error_backward))?;
    let late = merge(recs.iter().map(|r| &r.release_lateness))?;
    if let Value::Object(o) = &mut v {
        o.insert(
            "delay_error_us".into(),
            pct_json(&both, "shim applied − requested delay", tables),
        );
        o.insert(
            "forward".into(),
            json!({"delay_error_us": pct_json(&fwd, "shim delay error forward", &mut Vec::new())}),
        );
        o.insert(
            "backward".into(),
            json!({"delay_error_us": pct_json(&bwd, "shim delay error backward", &mut Vec::new())}),
        );
        o.insert(
            "release_lateness_us".into(),
            pct_json(&late, "shim release lateness", tables),
        );
    }
    Ok(v)
}

fn rx_of<'a>(procs: &[&'a ProcessResult], hop: Hop) -> Vec<&'a HopRx> {
    procs
        .iter()
        .flat_map(|p| p.rx.iter())
        .filter(|r| r.hop == hop)
        .collect()
}

fn sent_of(procs: &[&ProcessResult], hop: Hop) -> u64 {
    procs
        .iter()
        .flat_map(|p| p.tx.iter())
        .filter(|t| t.hop == hop)
        .map(|t| t.sent)
        .sum()
}

fn hops_json(
    m: &[&ProcessResult],
    s: &[&ProcessResult],
    sh: &[&ProcessResult],
    tables: &mut Vec<(String, Percentiles)>,
) -> Result<Value, SuperviseError> {
    let mut out = serde_json::Map::new();
    let legs: [(Hop, &[&ProcessResult], &[&ProcessResult]); 4] = [
        (Hop::MasterToShim, m, sh),
        (Hop::ShimToSlave, sh, s),
        (Hop::SlaveToShim, s, sh),
        (Hop::ShimToMaster, sh, m),
    ];
    for (hop, senders, receivers) in legs {
        let sent = sent_of(senders, hop);
        let rx = rx_of(receivers, hop);
        let delivered: u64 = rx.iter().map(|r| r.accepted).sum();
        let rejected: u64 = rx.iter().map(|r| r.rejected).sum();
        let mut rejects = Rejects::default();
        for r in &rx {
            rejects.add(&r.rejects);
        }
        let lat = merge(rx.iter().map(|r| &r.latency))?;
        out.insert(
            hop.name().into(),
            json!({
                "sent": sent,
                "delivered": delivered,
                // Sent but never accepted by the receiver: lost in a dead
                // process, sent after the receiver stopped, or overflowed.
                "dropped": sent.saturating_sub(delivered),
                "rejected": rejected,
                "rejects": rejects,
                "latency_us": pct_json(&lat, &format!("hop {hop} latency"), tables),
            }),
        );
    }
    Ok(Value::Object(out))
}

fn steady_json(procs: &[&ProcessResult]) -> Value {
    Value::Array(
        procs
            .iter()
            .map(|p| {
                json!({
                    "incarnation": p.incarnation,
                    "cycles": p.steady_state_cycles,
                    "allocs": p.steady_state_allocs,
                    "ipc_allocs": p.steady_state_ipc_allocs,
                    "system_allocs": p.steady_state_system_allocs,
                    "minor_faults": p.steady_state_minor_faults,
                })
            })
            .collect(),
    )
}

/// The simulator's `link` section: the shim's delay-line accounting plus the
/// receivers' rejections.
fn link_json(sh: &[&ProcessResult], m: &[&ProcessResult], s: &[&ProcessResult]) -> Value {
    let mut fwd = LinkRecord::default();
    let mut bwd = LinkRecord::default();
    for r in sh.iter().filter_map(|p| p.shim.as_ref()) {
        fwd.add(&r.forward);
        bwd.add(&r.backward);
    }
    let rej = |procs: &[&ProcessResult], hop: Hop| -> u64 {
        rx_of(procs, hop).iter().map(|r| r.rejected).sum()
    };
    let one = |l: &LinkRecord, rejected: u64| {
        json!({
            "sent": l.sent,
            "delivered": l.delivered,
            "lost_by_model": l.lost_by_model,
            "dropped_late": l.dropped_late,
            "superseded": l.superseded,
            "overflow": l.overflow,
            "in_flight": l.in_flight,
            "rejected": rejected,
        })
    };
    json!({
        "forward": one(&fwd, rej(s, Hop::ShimToSlave)),
        "backward": one(&bwd, rej(m, Hop::ShimToMaster)),
    })
}

/// Adds `timing.safe_states` (every stretch per side, faults or not, e.g. a
/// frozen link) and, to each fault, the survivors' first stretch that was
/// still on at or after the fault (same rule as `safe_state_s`).
fn annotate_safe_states<S: Scenario>(run: &mut ModeRun<S>, master_dt: f64, slave_dt: f64) {
    let master = safe_state_spans(
        Role::Master,
        run.master.iter().map(|r| (r.t_s(), r.watchdog())),
        master_dt,
    );
    let slave = safe_state_spans(
        Role::Slave,
        run.slave.iter().map(|r| (r.t_s(), r.watchdog())),
        slave_dt,
    );
    for f in run.faults.iter_mut() {
        let survivors: &[(&[SafeState], f64)] = match f.process {
            Role::Slave => &[(&master, master_dt)],
            Role::Master => &[(&slave, slave_dt)],
            _ => &[(&master, master_dt), (&slave, slave_dt)],
        };
        for (spans, dt) in survivors {
            if let Some(s) = spans.iter().find(|s| s.from_s + dt >= f.at_s) {
                f.safe_states.push(SafeState {
                    after_fault_s: Some(s.from_s - f.at_s),
                    ..s.clone()
                });
            }
        }
    }
    if let serde_json::Value::Object(o) = &mut run.timing {
        o.insert(
            "safe_states".into(),
            serde_json::json!({ "master": master, "slave": slave }),
        );
    }
}
