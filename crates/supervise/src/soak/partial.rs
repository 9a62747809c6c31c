//! `soak.json` while the soak runs, from the processes' live snapshots, and
//! the progress line printed from it.

use std::collections::BTreeMap;

use protocol::{Hop, LinkCounts, Role};
use ptdpc::PcMode;
use results::snapshot::Snapshot;
use rt::Percentiles;
use serde::Serialize;

use super::{PerRole, ROLES, SoakOpts};

/// One hop's counters while running.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct PartialHop {
    pub sent: u64,
    pub delivered: u64,
    pub dropped_by_model: u64,
    pub in_flight: u64,
    /// Always `null` here: only the final per-sequence verdict knows it.
    pub unexplained_loss: Option<u64>,
    /// `sent − delivered − dropped_by_model − in_flight`, from snapshots
    /// taken at slightly different instants.
    pub unexplained_loss_estimate: i64,
    pub duplicates: u64,
    pub reordered: u64,
}

/// The partial `soak.json` (`"complete": false`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PartialSummary {
    pub complete: bool,
    pub invariants_held: bool,
    pub violations: Vec<String>,
    pub note: &'static str,
    pub elapsed_s: f64,
    pub duration_s: f64,
    pub pc: PcMode,
    pub namespace: String,
    pub hops: BTreeMap<Hop, PartialHop>,
    /// Per role; `null` for a process without a snapshot yet.
    pub run_t_s: PerRole<Option<f64>>,
    pub cycles: PerRole<Option<u64>>,
    pub missed_deadlines: PerRole<Option<u64>>,
    pub rejected: PerRole<Option<u64>>,
    pub rss_kib_start: PerRole<Option<u64>>,
    pub rss_kib_end: PerRole<Option<u64>>,
    pub rt_minor_faults: PerRole<Option<u64>>,
    pub timing_us: PerRole<Option<BTreeMap<String, Percentiles>>>,
}

/// `soak.json` while the soak runs, from the processes' live counters. The
/// per-sequence verdict needs the final sets; until then each hop shows its
/// counters and an estimate of the unexplained loss (snapshots of different
/// processes are taken at slightly different instants).
pub fn partial_summary(
    opts: &SoakOpts,
    snaps: &BTreeMap<Role, Snapshot>,
    elapsed_s: f64,
) -> PartialSummary {
    let counters = |r: Role| snaps.get(&r).map(|s| s.counters).unwrap_or_default();
    let (master, slave, shim) = (
        counters(Role::Master),
        counters(Role::Slave),
        counters(Role::Shim),
    );
    let sent = |c: &protocol::Counters, h: Hop| c.sent.get(h).copied().unwrap_or(0);
    let rx = |c: &protocol::Counters, h: Hop| c.received.get(h).copied().unwrap_or_default();
    // Into the shim: plain IPC. Out of it: what the link was offered, lost
    // and holds, against what the far side received.
    let ipc = |sent: u64, to: &protocol::Counters, h: Hop| hop(sent, rx(to, h), None);
    let link = |l: Option<&LinkCounts>, to: &protocol::Counters, h: Hop| {
        let l = l.copied().unwrap_or_default();
        hop(l.offered, rx(to, h), Some(l))
    };
    let hops = BTreeMap::from([
        (
            Hop::MasterToShim,
            ipc(sent(&master, Hop::MasterToShim), &shim, Hop::MasterToShim),
        ),
        (
            Hop::ShimToSlave,
            link(shim.forward.as_ref(), &slave, Hop::ShimToSlave),
        ),
        (
            Hop::SlaveToShim,
            ipc(sent(&slave, Hop::SlaveToShim), &shim, Hop::SlaveToShim),
        ),
        (
            Hop::ShimToMaster,
            link(shim.backward.as_ref(), &master, Hop::ShimToMaster),
        ),
    ]);
    let mut violations = Vec::new();
    let stale_after_s = 3.0 * opts.interval_s + 10.0;
    for r in ROLES {
        match snaps.get(&r).map(|s| s.t_s) {
            None if elapsed_s > stale_after_s => {
                violations.push(format!("{r}: no live snapshot"));
            }
            Some(t) if t + stale_after_s < elapsed_s => {
                violations.push(format!("{r}: snapshot stale since {t:.1} s (died?)"));
            }
            _ => {}
        }
        if let Some(s) = snaps.get(&r)
            && let (Some(a), Some(b)) = (s.rss_kib_start, s.rss_kib)
            && b > a + opts.rss_tolerance_kib
        {
            violations.push(format!("{r}: resident set grew {} KiB", b - a));
        }
    }
    // In the file's (name) order, as the violations have always been listed.
    let mut by_name: Vec<(&Hop, &PartialHop)> = hops.iter().collect();
    by_name.sort_by_key(|(h, _)| h.name());
    for (h, p) in by_name {
        if p.duplicates > 0 {
            violations.push(format!("{h}: duplicates"));
        }
    }
    let per =
        |f: &dyn Fn(&Snapshot) -> Option<u64>| PerRole::from_fn(|r| snaps.get(&r).and_then(f));
    PartialSummary {
        complete: false,
        invariants_held: violations.is_empty(),
        violations,
        note: "partial: counters while running; the per-sequence verdict is in the final soak.json",
        elapsed_s,
        duration_s: opts.duration_s,
        pc: opts.pc,
        namespace: opts.namespace.clone(),
        hops,
        run_t_s: PerRole::from_fn(|r| snaps.get(&r).map(|s| s.t_s)),
        cycles: per(&|s| Some(s.counters.cycles)),
        missed_deadlines: per(&|s| Some(s.counters.missed_deadlines)),
        rejected: per(&|s| Some(s.counters.rejected)),
        rss_kib_start: per(&|s| s.rss_kib_start),
        rss_kib_end: per(&|s| s.rss_kib),
        rt_minor_faults: per(&|s| s.rt_minor_faults),
        timing_us: PerRole::from_fn(|r| snaps.get(&r).map(|s| s.hists_us.clone())),
    }
}

/// One hop from its sender's count and its receiver's lane (and, through
/// the link, what the shim's model lost and holds).
fn hop(sent: u64, rx: protocol::RxCounts, link: Option<LinkCounts>) -> PartialHop {
    let (model, in_flight) = link.map_or((0, 0), |l| (l.lost, l.in_flight));
    let est = sent as i64 - rx.received as i64 - model as i64 - in_flight as i64;
    PartialHop {
        sent,
        delivered: rx.received,
        dropped_by_model: model,
        in_flight,
        unexplained_loss: None,
        unexplained_loss_estimate: est,
        duplicates: rx.duplicates,
        reordered: rx.reordered,
    }
}

/// One progress line from a partial summary.
pub fn progress_line(v: &PartialSummary) -> String {
    let rss = |r: Option<u64>| r.map_or("-".to_string(), |k| format!("{:.1}", k as f64 / 1024.0));
    let sum = |p: &PerRole<Option<u64>>| {
        p.iter()
            .into_iter()
            .map(|(_, v)| v.unwrap_or(0))
            .sum::<u64>()
    };
    let (el, dur) = (v.elapsed_s, v.duration_s);
    let cycles = |c: Option<u64>| c.unwrap_or(0);
    format!(
        "[{el:>7.0} s / {dur:.0} s, {:>6.0} s left] cycles m {} s {} sh {} | missed {} | RSS MiB m {} s {} sh {} | rejected {} | {}",
        (dur - el).max(0.0),
        cycles(v.cycles.master),
        cycles(v.cycles.slave),
        cycles(v.cycles.shim),
        sum(&v.missed_deadlines),
        rss(v.rss_kib_end.master),
        rss(v.rss_kib_end.slave),
        rss(v.rss_kib_end.shim),
        sum(&v.rejected),
        if v.invariants_held {
            "ok so far"
        } else {
            "INVARIANT BROKEN"
        }
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::soak::RSS_TOLERANCE_KIB;
    use protocol::{Counters, RxCounts};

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
            hil: false,
        }
    }

    fn snap(role: Role, counters: Counters, rss0: u64, rss: u64) -> Snapshot {
        Snapshot {
            role,
            pid: 1,
            incarnation: 0,
            last: false,
            t_s: 19.0,
            intervals: 2,
            counters,
            rows_written: 0,
            rows_dropped: 0,
            rss_kib: Some(rss),
            rss_kib_start: Some(rss0),
            rss_kib_max: Some(rss),
            rt_minor_faults: Some(0),
            hists_us: BTreeMap::new(),
        }
    }

    fn rx(received: u64, duplicates: u64) -> RxCounts {
        RxCounts {
            received,
            duplicates,
            ..RxCounts::default()
        }
    }

    #[test]
    fn partial_summary_flags_duplicates_and_growth() {
        let mut master = Counters {
            cycles: 20000,
            ..Counters::default()
        };
        master.sent.insert(Hop::MasterToShim, 20000);
        let mut slave = Counters::default();
        slave.received.insert(Hop::ShimToSlave, rx(18000, 0));
        let mut shim = Counters {
            forward: Some(LinkCounts {
                offered: 20000,
                lost: 1200,
                in_flight: 800,
                overflow: 0,
            }),
            ..Counters::default()
        };
        shim.received.insert(Hop::MasterToShim, rx(20000, 0));
        let mut snaps = BTreeMap::from([
            (Role::Master, snap(Role::Master, master, 9000, 9100)),
            (Role::Slave, snap(Role::Slave, slave, 8000, 8000)),
            (Role::Shim, snap(Role::Shim, shim, 7000, 7000)),
        ]);
        let v = partial_summary(&opts(), &snaps, 20.0);
        assert!(!v.complete);
        assert!(v.invariants_held, "{v:?}");
        let s2s = v.hops[&Hop::ShimToSlave];
        assert_eq!(
            (s2s.dropped_by_model, s2s.unexplained_loss_estimate),
            (1200, 0)
        );
        assert!(progress_line(&v).contains("ok so far"));
        let j = serde_json::to_value(&v).unwrap();
        assert_eq!(j["hops"]["shim_to_slave"]["dropped_by_model"], 1200);
        assert_eq!(
            j["hops"]["shim_to_slave"]["unexplained_loss"],
            serde_json::Value::Null
        );
        assert_eq!(j["cycles"]["master"], 20000);
        assert_eq!(j["pc"], "ptdpc");

        slave.received.insert(Hop::ShimToSlave, rx(18000, 2));
        snaps.insert(
            Role::Slave,
            snap(Role::Slave, slave, 8000, 8000 + RSS_TOLERANCE_KIB + 1),
        );
        let v = partial_summary(&opts(), &snaps, 20.0);
        assert!(!v.invariants_held);
        assert_eq!(v.violations.len(), 2, "{v:?}");
        assert!(progress_line(&v).contains("BROKEN"));
    }
}
