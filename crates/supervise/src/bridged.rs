//! Per-sequence accounting of a deployment whose processes were started by
//! hand, possibly on two hosts joined by `telepass bridge` (`telepass
//! account`): every sequence number a process sent on a hop was delivered,
//! dropped by the shim's link model or policy, in flight at the stop, or,
//! on a hop that crosses the bridge, **lost in transit** (the network or a
//! bridge was down). A loss on a hop that does not cross the bridge is
//! still unexplained, and a phantom, a duplicate or disallowed reordering
//! breaks any hop, as in the soak.
//!
//! Which hops cross follows the placement (`[deploy]`): with the shim on
//! the master's host the bridge carries `shim_to_slave` and `slave_to_shim`;
//! on the slave's host `master_to_shim` and `shim_to_master`; without a shim
//! `master_to_slave` and `slave_to_master`. The bridge itself keeps no
//! per-sequence record (iceoryx2's link counts, it does not mark), so a
//! transit loss is known by its sequence numbers, and their send times on
//! the run's timeline say when the link was down.

use std::path::{Path, PathBuf};

use config::{Experiment, ShimPlacement};
use protocol::{Hop, Role};
use results::files::{read_json, result_path};
use results::result::ProcessResult;
use results::seqfile::{Direction, LinkSeq, SeqFile};
use serde::Serialize;
use telemetry::seqmap::{SeqDump, SeqSet};

use crate::SuperviseError;
use crate::accounting::{self, HopAccount};
use crate::soak::IN_FLIGHT_MARGIN_S;

/// The verdict on one hop.
#[derive(Debug, Clone, Serialize)]
pub struct HopVerdict {
    pub hop: Hop,
    pub crosses_bridge: bool,
    /// `sent = delivered + dropped_by_model + dropped_by_policy +
    /// lost_in_transit + unexplained_loss` (`in_flight_at_stop` excluded).
    pub account: HopAccount,
    pub lost_in_transit: u64,
    /// The lost sequence numbers, and when they were sent (s on the run's
    /// timeline: seq k at (k − 1) · period).
    pub lost_seqs: SeqSet,
    pub lost_sent_s: Vec<[f64; 2]>,
    pub held: bool,
}

/// The verdict on a deployment.
#[derive(Debug, Clone, Serialize)]
pub struct Verdict {
    pub shim: &'static str,
    pub bridged: bool,
    /// The stop as the processes saw it (s on the run's timeline).
    pub stop_s: f64,
    pub hops: Vec<HopVerdict>,
    pub invariants_held: bool,
    pub violations: Vec<String>,
}

/// The first incarnation's files of `role` in any of `dirs`.
fn find(dirs: &[PathBuf], role: Role) -> Option<(SeqFile, ProcessResult)> {
    dirs.iter().find_map(|d| {
        let seq = read_json::<SeqFile>(&result_path(d, role, 0, "seq.json")).ok()?;
        let res = read_json::<ProcessResult>(&result_path(d, role, 0, "json")).ok()?;
        Some((seq, res))
    })
}

/// How a hop is judged: who sent it, who received it, whether the shim's
/// link model stood between, whether it crosses the bridge.
struct Leg {
    hop: Hop,
    from: Role,
    to: Role,
    link: Option<Direction>,
    crosses: bool,
    period_s: f64,
    window_s: f64,
}

fn legs(exp: &Experiment) -> Result<Vec<Leg>, SuperviseError> {
    let d = &exp.deploy;
    let p = |hz: f64| {
        config::period_ns(hz)
            .map(|ns| ns as f64 * 1e-9)
            .ok_or(SuperviseError::Rate { hz })
    };
    let (fwd_p, bwd_p) = (p(exp.master_hz)?, p(exp.slave_hz)?);
    let fwd_w = accounting::max_delay_s(&exp.link_forward) + IN_FLIGHT_MARGIN_S;
    let bwd_w = accounting::max_delay_s(&exp.link_backward) + IN_FLIGHT_MARGIN_S;
    let leg = |hop, from, to, link, crosses, period_s, window_s| Leg {
        hop,
        from,
        to,
        link,
        crosses: crosses && d.bridged,
        period_s,
        window_s,
    };
    let (m, s, sh) = (Role::Master, Role::Slave, Role::Shim);
    let (f, b) = (Some(Direction::Forward), Some(Direction::Backward));
    let slave_side = d.shim == ShimPlacement::WithSlave;
    Ok(match d.shim {
        ShimPlacement::None => vec![
            leg(
                Hop::MasterToSlave,
                m,
                s,
                None,
                true,
                fwd_p,
                IN_FLIGHT_MARGIN_S,
            ),
            leg(
                Hop::SlaveToMaster,
                s,
                m,
                None,
                true,
                bwd_p,
                IN_FLIGHT_MARGIN_S,
            ),
        ],
        _ => vec![
            leg(Hop::MasterToShim, m, sh, None, slave_side, fwd_p, fwd_w),
            leg(Hop::ShimToSlave, sh, s, f, !slave_side, fwd_p, fwd_w),
            leg(Hop::SlaveToShim, s, sh, None, !slave_side, bwd_p, bwd_w),
            leg(Hop::ShimToMaster, sh, m, b, slave_side, bwd_p, bwd_w),
        ],
    })
}

/// Judges the deployment from the result folders of its processes (one per
/// host, or one for all).
pub fn account_dirs(exp: &Experiment, dirs: &[PathBuf]) -> Result<Verdict, SuperviseError> {
    let mut roles = vec![Role::Master, Role::Slave];
    if exp.deploy.shim.has_shim() {
        roles.push(Role::Shim);
    }
    let mut files = Vec::new();
    let mut violations = Vec::new();
    for role in roles {
        match find(dirs, role) {
            Some(f) => files.push((role, f)),
            None => violations.push(format!(
                "{role}: no {} in {}",
                result_path(Path::new(""), role, 0, "seq.json").display(),
                dirs.iter()
                    .map(|d| d.display().to_string())
                    .collect::<Vec<_>>()
                    .join(", ")
            )),
        }
    }
    let get = |r: Role| files.iter().find(|(role, _)| *role == r).map(|(_, f)| f);
    let stop_s = files
        .iter()
        .map(|(_, (_, res))| res.last_step_t_s)
        .fold(f64::INFINITY, f64::min);
    let stop_s = if stop_s.is_finite() { stop_s } else { 0.0 };
    let empty = SeqDump::default();
    let mut hops = Vec::new();
    for leg in legs(exp)? {
        let sent_dump = get(leg.from)
            .and_then(|(s, _)| s.tx(leg.hop))
            .unwrap_or(&empty);
        let recv = get(leg.to)
            .and_then(|(s, _)| s.rx(leg.hop))
            .unwrap_or(&empty);
        let cut = accounting::cut_seq(stop_s + leg.period_s, leg.period_s, leg.window_s);
        let link: Option<&LinkSeq> = leg
            .link
            .and_then(|d| get(Role::Shim).and_then(|(s, _)| s.link(d)));
        let (mut a, lost) = match (leg.link, link) {
            (None, _) => {
                let a = accounting::ipc_hop(sent_dump, recv, cut);
                let lost = accounting::difference(&sent_dump.set, &[&recv.set]);
                (a, lost)
            }
            (Some(d), l) => {
                let unknown = LinkSeq::unknown(d);
                let l = l.unwrap_or(&unknown);
                // The shim's own record of what it forwarded on this hop.
                let fwd = sent_dump;
                let a = accounting::link_hop(&l.offered, l, fwd, recv, cut);
                // Forwarded by the shim, never delivered: lost after the shim.
                let lost = accounting::difference(&fwd.set, &[&recv.set]);
                (a, lost)
            }
        };
        let lost = SeqSet::from_seqs(lost.iter().filter(|&s| s < cut));
        let lost_in_transit = if leg.crosses {
            // What the bridge or the network lost is explained, and counted.
            let n = a.unexplained_loss.min(lost.len());
            a.unexplained_loss -= n;
            n
        } else {
            0
        };
        a.held = a.unexplained_loss == 0
            && a.phantom == 0
            && a.duplicates == 0
            && a.unrecorded == 0
            && (a.reorder_allowed || a.reordered == 0);
        if !a.held {
            violations.push(format!(
                "{}: unexplained loss {}, phantom {}, duplicates {}, reordered {}{}",
                leg.hop,
                a.unexplained_loss,
                a.phantom,
                a.duplicates,
                a.reordered,
                if a.reorder_allowed { " (allowed)" } else { "" }
            ));
        }
        let at = |s: u64| (s.saturating_sub(1)) as f64 * leg.period_s;
        let lost_sent_s = lost.ranges.iter().map(|&[x, y]| [at(x), at(y)]).collect();
        hops.push(HopVerdict {
            hop: leg.hop,
            crosses_bridge: leg.crosses,
            held: a.held,
            account: a,
            lost_in_transit: if leg.crosses { lost_in_transit } else { 0 },
            lost_seqs: if leg.crosses { lost } else { SeqSet::default() },
            lost_sent_s: if leg.crosses { lost_sent_s } else { Vec::new() },
        });
    }
    Ok(Verdict {
        shim: exp.deploy.shim.name(),
        bridged: exp.deploy.bridged,
        stop_s,
        invariants_held: violations.is_empty(),
        hops,
        violations,
    })
}

/// The verdict as a table, one hop a line.
pub fn render(v: &Verdict) -> String {
    let mut out = format!(
        "{:<16} {:>7} {:>9} {:>7} {:>7} {:>9} {:>7} {:>11} {:>5}  bridge\n",
        "hop", "sent", "delivered", "model", "policy", "transit", "flight", "unexplained", "dups"
    );
    for h in &v.hops {
        let a = &h.account;
        out.push_str(&format!(
            "{:<16} {:>7} {:>9} {:>7} {:>7} {:>9} {:>7} {:>11} {:>5}  {}\n",
            h.hop.name(),
            a.sent,
            a.delivered,
            a.dropped_by_model,
            a.dropped_by_policy,
            h.lost_in_transit,
            a.in_flight_at_stop,
            a.unexplained_loss,
            a.duplicates,
            if h.crosses_bridge { "crosses" } else { "-" }
        ));
        for r in &h.lost_sent_s {
            out.push_str(&format!(
                "  lost in transit: sent {:.3}..{:.3} s\n",
                r[0], r[1]
            ));
        }
    }
    out.push_str(&format!(
        "invariants held: {}\n",
        if v.invariants_held { "yes" } else { "no" }
    ));
    for x in &v.violations {
        out.push_str(&format!("  violation: {x}\n"));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn exp(deploy: &str) -> Experiment {
        Experiment::parse(deploy, "x.toml", Path::new(".")).unwrap()
    }

    #[test]
    fn the_placement_decides_which_hops_cross() {
        let cross = |text: &str| -> Vec<(Hop, bool)> {
            legs(&exp(text))
                .unwrap()
                .iter()
                .map(|l| (l.hop, l.crosses))
                .collect()
        };
        assert_eq!(
            cross("[deploy]\nshim = \"none\"\nbridged = true\n"),
            [(Hop::MasterToSlave, true), (Hop::SlaveToMaster, true)]
        );
        assert_eq!(
            cross("[deploy]\nshim = \"with_master\"\nbridged = true\n"),
            [
                (Hop::MasterToShim, false),
                (Hop::ShimToSlave, true),
                (Hop::SlaveToShim, true),
                (Hop::ShimToMaster, false)
            ]
        );
        assert_eq!(
            cross("[deploy]\nshim = \"with_slave\"\nbridged = true\n")[0],
            (Hop::MasterToShim, true)
        );
        // On one host nothing crosses.
        assert!(cross("[deploy]\nshim = \"none\"\n").iter().all(|(_, c)| !c));
    }
}
