//! The per-sequence verdict at the end of a soak: the final `soak.json`.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use config::Experiment;
use link::ReorderPolicy;
use protocol::{Hop, Role};
use ptdpc::PcMode;
use results::files::{read_json, result_path};
use results::result::{ProcessResult, StopReason};
use results::seqfile::{Direction, LinkSeq, SeqFile};
use serde::Serialize;
use serde_json::Value;
use telemetry::seqmap::{SeqDump, SeqSet};
use teleop::Scenario;

use super::{IN_FLIGHT_MARGIN_S, PerDirection, PerRole, ROLES, SoakOpts};
use crate::accounting::{self, HopAccount};
use crate::error::period_ns;
use crate::{Fault, ModeRun, SuperviseError};

/// What the shim's link did on a hop through it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct LinkSide {
    pub forwarded_by_shim: u64,
    pub overflow: u64,
    pub reorder_policy: ReorderPolicy,
}

/// One hop's verdict: the account, and what is known beside it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct HopVerdict {
    #[serde(flatten)]
    pub account: HopAccount,
    #[serde(flatten)]
    pub link: Option<LinkSide>,
    /// Per hop (not end to end): samples the receiver's validator refused.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rejected_by_receiver: Option<u64>,
}

/// A per-role figure and its maximum.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct WithMax<T, M> {
    #[serde(flatten)]
    pub per: PerRole<T>,
    pub max: M,
}

/// A per-role count and its total.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct WithTotal {
    #[serde(flatten)]
    pub per: PerRole<Option<u64>>,
    pub total: u64,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SoakFiles {
    pub processes: String,
    pub hlog: Vec<String>,
}

/// The soak's merged recording (`--record`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RecordingRef {
    pub path: PathBuf,
    pub messages: u64,
    pub damaged_inputs: usize,
}

/// The final `soak.json`. Per-role figures are `null` for a process that
/// wrote no result.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SoakSummary {
    pub complete: bool,
    pub invariants_held: bool,
    pub violations: Vec<String>,
    /// Stopped before its duration (a signal, a stop command).
    pub interrupted: bool,
    pub duration_s: f64,
    pub stopped_at_s: f64,
    pub elapsed_s: f64,
    pub pc: PcMode,
    pub namespace: String,
    pub config: String,
    pub interval_s: f64,
    pub in_flight_window_s: PerDirection<f64>,
    pub hops: BTreeMap<Hop, HopVerdict>,
    pub end_to_end: PerDirection<HopVerdict>,
    pub rss_kib_start: WithMax<Option<u64>, u64>,
    pub rss_kib_end: WithMax<Option<u64>, u64>,
    pub rss_growth_kib: PerRole<Option<i64>>,
    pub rss_tolerance_kib: u64,
    pub minor_faults_steady_state: WithMax<Option<u64>, Option<u64>>,
    pub missed_deadlines: WithTotal,
    pub cycles: PerRole<Option<u64>>,
    pub steady_state_allocs: PerRole<Option<u64>>,
    pub steady_state_system_allocs: PerRole<Option<u64>>,
    pub rejected: PerRole<Option<u64>>,
    pub timing: Value,
    pub faults: Vec<Fault>,
    pub files: SoakFiles,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub recording: Option<RecordingRef>,
}

/// The per-sequence verdict and the final `soak.json`.
pub fn final_summary<S: Scenario>(
    exp: &Experiment,
    opts: &SoakOpts,
    run: &ModeRun<S>,
    dir: &Path,
    elapsed_s: f64,
) -> Result<SoakSummary, SuperviseError> {
    let mut violations: Vec<String> = Vec::new();
    let seqs = read_seq_files(dir, &mut violations);
    for f in &run.faults {
        violations.push(format!("{} died at {:.3} s: {}", f.process, f.at_s, f.exit));
    }
    let procs = first_incarnations(run);
    let interrupted =
        run.interrupted || procs.values().any(|p| p.stopped_by != StopReason::Duration);
    // The run's stop as the processes saw it (earlier than planned when
    // interrupted): samples sent in the last delay window before it are in
    // flight.
    let stop_s = procs
        .values()
        .map(|p| p.last_step_t_s)
        .fold(opts.duration_s, f64::min);
    let cuts = Cuts::new(exp, stop_s)?;

    let sources = Sources::new(&seqs, &procs);
    let hops = sources.hops(&cuts);
    let end_to_end = sources.end_to_end(&cuts);
    note_broken_accounts(&hops, &end_to_end, &mut violations);
    let rss = Rss::measure(&seqs, opts.rss_tolerance_kib, &mut violations);

    let per = |f: &dyn Fn(&ProcessResult) -> Option<u64>| per_process(&procs, f);
    let held = violations.is_empty();
    Ok(SoakSummary {
        complete: true,
        invariants_held: held,
        violations,
        interrupted,
        duration_s: opts.duration_s,
        stopped_at_s: stop_s,
        elapsed_s,
        pc: opts.pc,
        namespace: opts.namespace.clone(),
        config: opts.config.display().to_string(),
        interval_s: opts.interval_s,
        in_flight_window_s: PerDirection {
            forward: cuts.fwd_window_s,
            backward: cuts.bwd_window_s,
        },
        hops: hops.into_iter().collect(),
        end_to_end,
        rss_kib_start: WithMax {
            per: rss.start,
            max: rss.max_start,
        },
        rss_kib_end: WithMax {
            per: rss.end,
            max: rss.max_end,
        },
        rss_growth_kib: rss.growth,
        rss_tolerance_kib: opts.rss_tolerance_kib,
        minor_faults_steady_state: minor_faults(&procs),
        missed_deadlines: missed_deadlines(&procs),
        cycles: per(&|p| Some(p.loop_timing.cycles)),
        steady_state_allocs: per(&|p| Some(p.steady_state_allocs)),
        steady_state_system_allocs: per(&|p| p.steady_state_system_allocs),
        rejected: per(&|p| Some(p.rx.iter().map(|r| r.rejected).sum())),
        timing: run.timing.clone(),
        faults: run.faults.clone(),
        files: SoakFiles {
            processes: dir.display().to_string(),
            hlog: ROLES.iter().map(|r| format!("{r}-0.hlog")).collect(),
        },
        recording: None,
    })
}

/// Each role's sequence accounting (`<role>-0.seq.json`); a missing or
/// unreadable one is a violation.
fn read_seq_files(dir: &Path, violations: &mut Vec<String>) -> BTreeMap<Role, SeqFile> {
    let mut seqs: BTreeMap<Role, SeqFile> = BTreeMap::new();
    for role in ROLES {
        match read_json::<SeqFile>(&result_path(dir, role, 0, "seq.json")) {
            Ok(f) => {
                seqs.insert(role, f);
            }
            Err(e) => violations.push(format!("{role}: no sequence accounting ({e})")),
        }
    }
    seqs
}

/// Each role's first incarnation's result, for the roles that wrote one.
fn first_incarnations<S: Scenario>(run: &ModeRun<S>) -> BTreeMap<Role, &ProcessResult> {
    ROLES
        .iter()
        .filter_map(|r| {
            run.processes
                .iter()
                .find(|p| p.role == *r && p.incarnation == 0)
                .map(|p| (*r, p))
        })
        .collect()
}

/// `f` of each role's result; `None` for a role without one.
fn per_process(
    procs: &BTreeMap<Role, &ProcessResult>,
    f: &dyn Fn(&ProcessResult) -> Option<u64>,
) -> PerRole<Option<u64>> {
    PerRole::from_fn(|r| procs.get(&r).and_then(|p| f(p)))
}

/// Each role's minor page faults over the steady state, and the most.
fn minor_faults(procs: &BTreeMap<Role, &ProcessResult>) -> WithMax<Option<u64>, Option<u64>> {
    WithMax {
        per: per_process(procs, &|p| p.steady_state_minor_faults),
        max: procs
            .values()
            .filter_map(|p| p.steady_state_minor_faults)
            .max(),
    }
}

/// Each role's missed deadlines, and their total.
fn missed_deadlines(procs: &BTreeMap<Role, &ProcessResult>) -> WithTotal {
    WithTotal {
        per: per_process(procs, &|p| Some(p.loop_timing.missed_deadlines)),
        total: procs.values().map(|p| p.loop_timing.missed_deadlines).sum(),
    }
}

/// Per direction: how long a sample may stay in flight, and the first
/// sequence number that may still be in flight at the stop.
struct Cuts {
    fwd_window_s: f64,
    bwd_window_s: f64,
    fwd: u64,
    bwd: u64,
}

impl Cuts {
    fn new(exp: &Experiment, stop_s: f64) -> Result<Self, SuperviseError> {
        let fwd_period_s = period_ns(exp.master_hz)? as f64 * 1e-9;
        let bwd_period_s = period_ns(exp.slave_hz)? as f64 * 1e-9;
        let fwd_window_s = accounting::max_delay_s(&exp.link_forward) + IN_FLIGHT_MARGIN_S;
        let bwd_window_s = accounting::max_delay_s(&exp.link_backward) + IN_FLIGHT_MARGIN_S;
        Ok(Self {
            fwd_window_s,
            bwd_window_s,
            fwd: accounting::cut_seq(stop_s + fwd_period_s, fwd_period_s, fwd_window_s),
            bwd: accounting::cut_seq(stop_s + bwd_period_s, bwd_period_s, bwd_window_s),
        })
    }
}

/// What the hop accounts are made of: each role's sequence file (empty
/// sets, an unknown link, for a role that wrote none) and its result.
struct Sources<'a> {
    seqs: &'a BTreeMap<Role, SeqFile>,
    procs: &'a BTreeMap<Role, &'a ProcessResult>,
    empty: SeqDump,
    unknown_forward: LinkSeq,
    unknown_backward: LinkSeq,
}

impl<'a> Sources<'a> {
    fn new(
        seqs: &'a BTreeMap<Role, SeqFile>,
        procs: &'a BTreeMap<Role, &'a ProcessResult>,
    ) -> Self {
        Self {
            seqs,
            procs,
            empty: SeqDump::default(),
            unknown_forward: LinkSeq::unknown(Direction::Forward),
            unknown_backward: LinkSeq::unknown(Direction::Backward),
        }
    }

    fn tx(&self, role: Role, hop: Hop) -> &SeqDump {
        self.seqs
            .get(&role)
            .and_then(|f| f.tx(hop))
            .unwrap_or(&self.empty)
    }

    fn rx(&self, role: Role, hop: Hop) -> &SeqDump {
        self.seqs
            .get(&role)
            .and_then(|f| f.rx(hop))
            .unwrap_or(&self.empty)
    }

    fn link(&self, d: Direction) -> &LinkSeq {
        let unknown = match d {
            Direction::Forward => &self.unknown_forward,
            Direction::Backward => &self.unknown_backward,
        };
        self.seqs
            .get(&Role::Shim)
            .and_then(|f| f.link(d))
            .unwrap_or(unknown)
    }

    /// Samples of `hop` that `role`'s validator refused.
    fn rejected(&self, role: Role, hop: Hop) -> u64 {
        self.procs
            .get(&role)
            .and_then(|p| p.rx.iter().find(|r| r.hop == hop))
            .map_or(0, |r| r.rejected)
    }

    /// An IPC hop between two processes.
    fn ipc(&self, from: Role, to: Role, hop: Hop, cut: u64) -> HopVerdict {
        HopVerdict {
            account: accounting::ipc_hop(self.tx(from, hop), self.rx(to, hop), cut),
            link: None,
            rejected_by_receiver: Some(self.rejected(to, hop)),
        }
    }

    /// Through the link: `sent` as given, delivered at the far receiver.
    fn through(&self, sent: &SeqSet, d: Direction, to: Role, cut: u64) -> HopVerdict {
        let l = self.link(d);
        let out_hop = d.hops().1;
        let fwd = self.tx(Role::Shim, out_hop);
        HopVerdict {
            account: accounting::link_hop(sent, l, fwd, self.rx(to, out_hop), cut),
            link: Some(LinkSide {
                forwarded_by_shim: fwd.count,
                overflow: l.overflow.len(),
                reorder_policy: l.reorder,
            }),
            rejected_by_receiver: None,
        }
    }

    /// The shim's hop out over the link in direction `d`: what the link was
    /// offered, delivered at `to`, with what `to` refused.
    fn shim_out(&self, d: Direction, to: Role, hop: Hop, cut: u64) -> HopVerdict {
        HopVerdict {
            rejected_by_receiver: Some(self.rejected(to, hop)),
            ..self.through(&self.link(d).offered, d, to, cut)
        }
    }

    /// The four hops, in the order of the loop.
    fn hops(&self, cuts: &Cuts) -> [(Hop, HopVerdict); 4] {
        [
            (
                Hop::MasterToShim,
                self.ipc(Role::Master, Role::Shim, Hop::MasterToShim, cuts.fwd),
            ),
            (
                Hop::ShimToSlave,
                self.shim_out(Direction::Forward, Role::Slave, Hop::ShimToSlave, cuts.fwd),
            ),
            (
                Hop::SlaveToShim,
                self.ipc(Role::Slave, Role::Shim, Hop::SlaveToShim, cuts.bwd),
            ),
            (
                Hop::ShimToMaster,
                self.shim_out(
                    Direction::Backward,
                    Role::Master,
                    Hop::ShimToMaster,
                    cuts.bwd,
                ),
            ),
        ]
    }

    /// Each direction from the sender's send to the far receiver.
    fn end_to_end(&self, cuts: &Cuts) -> PerDirection<HopVerdict> {
        PerDirection {
            forward: self.through(
                &self.tx(Role::Master, Hop::MasterToShim).set,
                Direction::Forward,
                Role::Slave,
                cuts.fwd,
            ),
            backward: self.through(
                &self.tx(Role::Slave, Hop::SlaveToShim).set,
                Direction::Backward,
                Role::Master,
                cuts.bwd,
            ),
        }
    }
}

/// A violation for each hop, then each direction end to end, whose
/// account did not hold.
fn note_broken_accounts(
    hops: &[(Hop, HopVerdict)],
    end_to_end: &PerDirection<HopVerdict>,
    violations: &mut Vec<String>,
) {
    for (hop, v) in hops {
        if !v.account.held {
            violations.push(format!("{hop}: {}", broken(&v.account)));
        }
    }
    for (name, v) in [
        ("end_to_end.forward", &end_to_end.forward),
        ("end_to_end.backward", &end_to_end.backward),
    ] {
        if !v.account.held {
            violations.push(format!("{name}: {}", broken(&v.account)));
        }
    }
}

/// Memory: each process's resident set over the steady state.
struct Rss {
    start: PerRole<Option<u64>>,
    end: PerRole<Option<u64>>,
    growth: PerRole<Option<i64>>,
    max_start: u64,
    max_end: u64,
}

impl Rss {
    /// From the sequence files' live ends; growth beyond `tolerance_kib`,
    /// or no figure from a role that wrote a file, is a violation.
    fn measure(
        seqs: &BTreeMap<Role, SeqFile>,
        tolerance_kib: u64,
        violations: &mut Vec<String>,
    ) -> Self {
        let live = |r: Role| seqs.get(&r).and_then(|f| f.live.as_ref());
        let start = PerRole::from_fn(|r| live(r).and_then(|l| l.rss_kib_start));
        let end = PerRole::from_fn(|r| live(r).and_then(|l| l.rss_kib_end));
        let (mut max_start, mut max_end) = (0u64, 0u64);
        let growth = PerRole::from_fn(|role| {
            let (a, b) = (
                live(role).and_then(|l| l.rss_kib_start),
                live(role).and_then(|l| l.rss_kib_end),
            );
            match (a, b) {
                (Some(a), Some(b)) => {
                    max_start = max_start.max(a);
                    max_end = max_end.max(b);
                    let g = b as i64 - a as i64;
                    if g > tolerance_kib as i64 {
                        violations.push(format!(
                            "{role}: resident set grew {g} KiB (tolerance {tolerance_kib} KiB)"
                        ));
                    }
                    Some(g)
                }
                _ => {
                    if seqs.get(&role).is_some() {
                        violations.push(format!("{role}: resident set not measured"));
                    }
                    None
                }
            }
        });
        Self {
            start,
            end,
            growth,
            max_start,
            max_end,
        }
    }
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_soak_without_files_fails_with_the_same_keys() {
        let exp = Experiment::embedded_default().unwrap();
        let dir = std::env::temp_dir().join(format!("soak-verdict-{}", std::process::id()));
        let opts = SoakOpts {
            exe: "telepass".into(),
            config: "soak.toml".into(),
            namespace: "ns".into(),
            duration_s: 10.0,
            interval_s: 2.0,
            out: dir.clone(),
            pc: PcMode::Tdpa,
            rss_tolerance_kib: super::super::RSS_TOLERANCE_KIB,
            record: None,
            hil: false,
        };
        let run = ModeRun::<teleop::Vehicle> {
            mode: PcMode::Tdpa,
            master: vec![],
            slave: vec![],
            metrics: teleop::Metrics::default(),
            timing: serde_json::json!({}),
            link: serde_json::json!({}),
            faults: vec![],
            processes: vec![],
            tables: vec![],
            simulated_s: 0.0,
            wall_s: 0.0,
            interrupted: false,
        };
        let s = final_summary(&exp, &opts, &run, &dir, 1.0).unwrap();
        assert!(!s.invariants_held && !s.interrupted);
        assert_eq!(s.violations.len(), 3, "{:?}", s.violations);
        assert!(s.violations[0].starts_with("master: no sequence accounting"));
        let v = serde_json::to_value(&s).unwrap();
        let keys: Vec<&str> = v.as_object().unwrap().keys().map(String::as_str).collect();
        assert_eq!(
            keys,
            [
                "complete",
                "config",
                "cycles",
                "duration_s",
                "elapsed_s",
                "end_to_end",
                "faults",
                "files",
                "hops",
                "in_flight_window_s",
                "interrupted",
                "interval_s",
                "invariants_held",
                "minor_faults_steady_state",
                "missed_deadlines",
                "namespace",
                "pc",
                "rejected",
                "rss_growth_kib",
                "rss_kib_end",
                "rss_kib_start",
                "rss_tolerance_kib",
                "steady_state_allocs",
                "steady_state_system_allocs",
                "stopped_at_s",
                "timing",
                "violations",
            ]
        );
        assert_eq!(v["pc"], "tdpa");
        assert_eq!(
            v["cycles"],
            serde_json::json!({"master": null, "shim": null, "slave": null})
        );
        assert_eq!(v["missed_deadlines"]["total"], 0);
        assert_eq!(v["rss_kib_start"]["max"], 0);
        let s2s = &v["hops"]["shim_to_slave"];
        assert!(s2s["reorder_policy"].is_string(), "{s2s}");
        assert_eq!(s2s["rejected_by_receiver"], 0);
        assert!(v["hops"]["master_to_shim"].get("reorder_policy").is_none());
        assert!(
            v["end_to_end"]["forward"]
                .get("rejected_by_receiver")
                .is_none()
        );
        assert_eq!(v["files"]["hlog"][2], "shim-0.hlog");
    }
}
