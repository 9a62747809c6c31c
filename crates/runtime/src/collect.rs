//! After a mode's run: read every process's result and rows, merge the
//! incarnations of a restarted process, compute the paper's metrics from the
//! rows with the simulator's accumulator, and build the `timing` section.

use std::path::Path;

use config::Experiment;
use ptdpc::PcMode;
use rt::Percentiles;
use serde::Serialize;
use serde_json::{Value, json};
use teleop::{MasterRow, Metrics, MetricsAccumulator, SlaveRow, UnitMap};

use crate::result::{LinkRecord, ProcessResult, read_result, result_path};
use crate::stats::{HistDump, HopRx};
use crate::{RuntimeError, period_ns};

/// One entry of `faults` in report.json.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Fault {
    pub pc: String,
    pub process: String,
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
    /// Each survivor's safe state after this fault (filled by the supervisor).
    pub safe_states: Vec<crate::supervisor::SafeState>,
}

/// Everything one mode's real-time run produced.
#[derive(Debug, Clone)]
pub struct ModeRun {
    pub mode: PcMode,
    pub master: Vec<MasterRow>,
    pub slave: Vec<SlaveRow>,
    pub metrics: Metrics,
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

#[allow(clippy::too_many_arguments)]
pub(crate) fn collect(
    exp: &Experiment,
    mode: PcMode,
    dir: &Path,
    incarnations: &[(&str, u32)],
    mut faults: Vec<Fault>,
    interrupted: bool,
    wall_s: f64,
) -> Result<ModeRun, RuntimeError> {
    let mut processes = Vec::new();
    let mut master = Vec::new();
    let mut slave = Vec::new();
    for (role, last) in incarnations {
        for inc in 0..=*last {
            let path = result_path(dir, role, inc, "json");
            if !path.exists() {
                // Killed before it could write (the crash is in `faults`).
                continue;
            }
            let r = read_result(&path)?;
            if let Some(f) = &r.rows_file {
                let rows_path = dir.join(f);
                match *role {
                    "master" => master.extend(report::read_master_csv(&rows_path)?),
                    "slave" => slave.extend(report::read_slave_csv(&rows_path)?),
                    _ => {}
                }
            }
            processes.push(r);
        }
    }
    master.sort_by(|a, b| a.t_s.total_cmp(&b.t_s));
    slave.sort_by(|a, b| a.t_s.total_cmp(&b.t_s));

    let master_dt = period_ns(exp.master_hz)? as f64 * 1e-9;
    let slave_dt = period_ns(exp.slave_hz)? as f64 * 1e-9;
    let mut acc = MetricsAccumulator::new(
        &UnitMap::from_experiment(exp),
        exp.feedback_gain_nm_per_lbf,
        exp.steering_ratio,
    );
    for r in &master {
        acc.on_master(r, master_dt);
    }
    for r in &slave {
        acc.on_slave(r, slave_dt);
    }

    for f in faults.iter_mut() {
        f.restarted_at_s = processes
            .iter()
            .find(|p| p.role == f.process && p.incarnation == f.incarnation + 1)
            .map(|p| p.joined_at_s);
        let m = safe_state_s(
            master.iter().map(|r| (r.t_s, r.watchdog)),
            f.at_s,
            master_dt,
        );
        let s = safe_state_s(slave.iter().map(|r| (r.t_s, r.watchdog)), f.at_s, slave_dt);
        f.safe_state_s = match f.process.as_str() {
            "slave" => m,
            "master" => s,
            _ => m.max(s),
        };
    }

    let by_role = |role: &str| -> Vec<&ProcessResult> {
        processes.iter().filter(|p| p.role == role).collect()
    };
    let (m, s, sh) = (by_role("master"), by_role("slave"), by_role("shim"));
    let mut tables = Vec::new();
    let timing = json!({
        "master": loop_json(&m, "master", &mut tables)?,
        "slave": loop_json(&s, "slave", &mut tables)?,
        "shim": shim_json(&sh, &mut tables)?,
        "hops": hops_json(&m, &s, &sh, &mut tables)?,
        "e2e": {
            "command_us": pct_json(&merge(s.iter().filter_map(|p| p.e2e.as_ref()))?, "e2e command (master send → slave use)", &mut tables),
            "feedback_us": pct_json(&merge(m.iter().filter_map(|p| p.e2e.as_ref()))?, "e2e feedback (slave send → master use)", &mut tables),
        },
        "steady_state": {
            "master": steady_json(&m),
            "slave": steady_json(&s),
            "shim": steady_json(&sh),
        },
    });
    let link = link_json(&sh, &m, &s);
    Ok(ModeRun {
        mode,
        master,
        slave,
        metrics: acc.finish(),
        timing,
        link,
        faults,
        processes,
        tables,
        simulated_s: exp_duration_s(incarnations, dir),
        wall_s,
        interrupted,
    })
}

/// The run length the processes were given (from any result), in s.
fn exp_duration_s(incarnations: &[(&str, u32)], dir: &Path) -> f64 {
    incarnations
        .iter()
        .find_map(|(role, _)| read_result(&result_path(dir, role, 0, "json")).ok())
        .map_or(0.0, |r| r.duration_ns as f64 * 1e-9)
}

/// Seconds the watchdog column stayed at 1 from its first trip at or after
/// `from_s` until it cleared (or the rows ended).
pub fn safe_state_s(rows: impl Iterator<Item = (f64, u8)>, from_s: f64, dt_s: f64) -> f64 {
    let mut tripped_at: Option<f64> = None;
    let mut last_t = None;
    for (t, wd) in rows {
        last_t = Some(t);
        if t + dt_s < from_s {
            continue;
        }
        match (tripped_at, wd != 0) {
            (None, true) => tripped_at = Some(t),
            (Some(t0), false) => return t - t0,
            _ => {}
        }
    }
    match (tripped_at, last_t) {
        (Some(t0), Some(t1)) => t1 + dt_s - t0,
        _ => 0.0,
    }
}

fn merge<'a>(parts: impl Iterator<Item = &'a HistDump>) -> Result<HistDump, RuntimeError> {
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
) -> Result<Value, RuntimeError> {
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
) -> Result<Value, RuntimeError> {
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

fn rx_of<'a>(procs: &[&'a ProcessResult], hop: &str) -> Vec<&'a HopRx> {
    procs
        .iter()
        .flat_map(|p| p.rx.iter())
        .filter(|r| r.hop == hop)
        .collect()
}

fn sent_of(procs: &[&ProcessResult], hop: &str) -> u64 {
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
) -> Result<Value, RuntimeError> {
    let mut out = serde_json::Map::new();
    let legs: [(&str, &[&ProcessResult], &[&ProcessResult]); 4] = [
        ("master_to_shim", m, sh),
        ("shim_to_slave", sh, s),
        ("slave_to_shim", s, sh),
        ("shim_to_master", sh, m),
    ];
    for (hop, senders, receivers) in legs {
        let sent = sent_of(senders, hop);
        let rx = rx_of(receivers, hop);
        let delivered: u64 = rx.iter().map(|r| r.accepted).sum();
        let rejected: u64 = rx.iter().map(|r| r.rejected).sum();
        let mut rejects = crate::stats::Rejects::default();
        for r in &rx {
            rejects.add(&r.rejects);
        }
        let lat = merge(rx.iter().map(|r| &r.latency))?;
        out.insert(
            hop.into(),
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
    let rej = |procs: &[&ProcessResult], hop: &str| -> u64 {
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
        "forward": one(&fwd, rej(s, "shim_to_slave")),
        "backward": one(&bwd, rej(m, "shim_to_master")),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn safe_state_from_the_watchdog_column() {
        let rows = |v: &[(f64, u8)]| v.to_vec();
        // Trips at 1.6, clears at 2.4.
        let r = [(1.0, 0), (1.4, 0), (1.6, 1), (2.0, 1), (2.4, 0), (2.6, 1)];
        assert!((safe_state_s(rows(&r).into_iter(), 1.2, 0.2) - 0.8).abs() < 1e-12);
        // Never clears: until the end of the rows.
        let r = [(1.0, 0), (1.2, 1), (1.4, 1)];
        assert!((safe_state_s(rows(&r).into_iter(), 1.0, 0.2) - 0.4).abs() < 1e-12);
        // Never trips.
        assert_eq!(
            safe_state_s(rows(&[(1.0, 0), (2.0, 0)]).into_iter(), 0.5, 0.2),
            0.0
        );
        // A trip well before the fault does not count.
        let r = [(0.2, 1), (0.4, 0), (3.0, 1), (3.2, 0)];
        assert!((safe_state_s(rows(&r).into_iter(), 2.5, 0.2) - 0.2).abs() < 1e-12);
    }
}
