//! Per-sequence accounting of one hop: every sent seq is delivered, dropped
//! by the link model, dropped by the reorder policy (as many as the delay
//! line says it dropped), or in flight at the stop (excluded); anything else
//! is unexplained loss. Pure: sets in, counts out.

use serde::{Deserialize, Serialize};

use results::seqfile::LinkSeq;
use telemetry::seqmap::{SeqDump, SeqSet};

/// A set as a bitmap, for O(1) membership while comparing.
#[derive(Debug, Clone, Default)]
pub struct Bits {
    words: Vec<u64>,
}

impl Bits {
    pub fn of(set: &SeqSet) -> Self {
        let n = set.max().map_or(0, |m| (m / 64 + 1) as usize);
        let mut words = vec![0u64; n];
        for s in set.iter() {
            words[(s / 64) as usize] |= 1 << (s % 64);
        }
        Self { words }
    }

    #[inline]
    pub fn contains(&self, seq: u64) -> bool {
        self.words
            .get((seq / 64) as usize)
            .is_some_and(|w| w & (1 << (seq % 64)) != 0)
    }
}

/// What one hop is checked against.
#[derive(Debug, Clone, Copy)]
pub struct HopSpec<'a> {
    pub sent: &'a SeqSet,
    pub delivered: &'a SeqSet,
    /// The link model's Lost verdicts (none on a pure IPC leg).
    pub dropped_by_model: Option<&'a SeqSet>,
    /// Seqs the delay line may have discarded by policy (offered, not lost,
    /// not forwarded, not refused, not held at the stop) and how many it
    /// says it discarded; candidates beyond that count are unexplained.
    pub policy_candidates: Option<&'a SeqSet>,
    pub policy_allowed: u64,
    /// Held by the shim at the stop: in flight, excluded.
    pub held_at_stop: Option<&'a SeqSet>,
    /// Seqs at or above this were sent in the final delay window: in
    /// flight at the stop, excluded.
    pub cut: u64,
    /// The receiver's counters.
    pub duplicates: u64,
    pub reordered: u64,
    /// Seqs the receiver could not record (0 or beyond its capacity).
    pub unrecorded: u64,
    /// Whether the hop's reorder policy lets samples overtake each other.
    pub reorder_allowed: bool,
}

/// The verdict on one hop. `sent = delivered + dropped_by_model +
/// dropped_by_policy + unexplained_loss`; `in_flight_at_stop` were excluded.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct HopAccount {
    pub sent: u64,
    pub delivered: u64,
    pub dropped_by_model: u64,
    pub dropped_by_policy: u64,
    pub in_flight_at_stop: u64,
    pub unexplained_loss: u64,
    /// Delivered but never sent, or delivered although the model lost it.
    pub phantom: u64,
    pub duplicates: u64,
    pub reordered: u64,
    pub reorder_allowed: bool,
    pub unrecorded: u64,
    pub held: bool,
}

/// Compares one hop by sequence number.
pub fn account(spec: &HopSpec) -> HopAccount {
    let delivered = Bits::of(spec.delivered);
    let sent_bits = Bits::of(spec.sent);
    let model = spec.dropped_by_model.map(Bits::of).unwrap_or_default();
    let policy = spec.policy_candidates.map(Bits::of).unwrap_or_default();
    let held = spec.held_at_stop.map(Bits::of).unwrap_or_default();
    let mut a = HopAccount {
        duplicates: spec.duplicates,
        reordered: spec.reordered,
        reorder_allowed: spec.reorder_allowed,
        unrecorded: spec.unrecorded,
        ..HopAccount::default()
    };
    for s in spec.sent.iter() {
        if s >= spec.cut || (held.contains(s) && !delivered.contains(s)) {
            a.in_flight_at_stop += 1;
            continue;
        }
        a.sent += 1;
        if delivered.contains(s) {
            a.delivered += 1;
            if model.contains(s) {
                a.phantom += 1;
            }
        } else if model.contains(s) {
            a.dropped_by_model += 1;
        } else if policy.contains(s) {
            a.dropped_by_policy += 1;
        } else {
            a.unexplained_loss += 1;
        }
    }
    if a.dropped_by_policy > spec.policy_allowed {
        a.unexplained_loss += a.dropped_by_policy - spec.policy_allowed;
        a.dropped_by_policy = spec.policy_allowed;
    }
    a.phantom += spec
        .delivered
        .iter()
        .filter(|&s| !sent_bits.contains(s))
        .count() as u64;
    a.held = a.unexplained_loss == 0
        && a.phantom == 0
        && a.duplicates == 0
        && a.unrecorded == 0
        && (a.reorder_allowed || a.reordered == 0);
    a
}

/// A pure IPC hop: what `sent` published against what `recv` drained.
pub fn ipc_hop(sent: &SeqDump, recv: &SeqDump, cut: u64) -> HopAccount {
    account(&HopSpec {
        sent: &sent.set,
        delivered: &recv.set,
        dropped_by_model: None,
        policy_candidates: None,
        policy_allowed: 0,
        held_at_stop: None,
        cut,
        duplicates: recv.duplicates,
        reordered: recv.reordered,
        unrecorded: recv.beyond,
        reorder_allowed: false,
    })
}

/// A hop through the shim's link: `sent` (what was offered to the link, or
/// what the first sender published, end to end) against what `recv`
/// drained, explained by the link's record `l` and what the shim
/// forwarded (`fwd`).
pub fn link_hop(sent: &SeqSet, l: &LinkSeq, fwd: &SeqDump, recv: &SeqDump, cut: u64) -> HopAccount {
    let candidates = difference(
        &l.offered,
        &[&l.lost, &fwd.set, &l.overflow, &l.in_flight_at_stop],
    );
    account(&HopSpec {
        sent,
        delivered: &recv.set,
        dropped_by_model: Some(&l.lost),
        policy_candidates: Some(&candidates),
        policy_allowed: l.policy_dropped + l.in_flight_unidentified,
        held_at_stop: Some(&l.in_flight_at_stop),
        cut,
        duplicates: recv.duplicates + fwd.duplicates,
        reordered: recv.reordered,
        unrecorded: recv.beyond + fwd.beyond,
        reorder_allowed: l.reorder == link::ReorderPolicy::DeliverAll,
    })
}

/// `a` minus every seq in `minus`.
pub fn difference(a: &SeqSet, minus: &[&SeqSet]) -> SeqSet {
    let bits: Vec<Bits> = minus.iter().map(|m| Bits::of(m)).collect();
    SeqSet::from_seqs(a.iter().filter(|&s| !bits.iter().any(|b| b.contains(s))))
}

/// First seq excluded as in flight: samples sent at `(seq − 1) · period_s`
/// in the last `window_s` of a `duration_s` run.
pub fn cut_seq(duration_s: f64, period_s: f64, window_s: f64) -> u64 {
    let t = (duration_s - window_s).max(0.0);
    if period_s > 0.0 {
        (t / period_s).floor() as u64 + 1
    } else {
        u64::MAX
    }
}

/// Longest delay the link model can give a sample (s), for the in-flight window.
pub fn max_delay_s(p: &link::LinkParams) -> f64 {
    let d = match &p.delay {
        link::DelayModel::Constant { delay_s } => *delay_s,
        link::DelayModel::Uniform { max_s, .. } => *max_s,
        // Truncated below only: 6 σ bounds it in practice.
        link::DelayModel::Normal { mean_s, std_s, .. } => mean_s + 6.0 * std_s,
        link::DelayModel::Trace { delays_s, .. } => delays_s.iter().copied().fold(0.0, f64::max),
    };
    d + p.relay_period_s.unwrap_or(0.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn set(v: impl IntoIterator<Item = u64>) -> SeqSet {
        SeqSet::from_seqs(v)
    }

    fn ipc<'a>(sent: &'a SeqSet, delivered: &'a SeqSet) -> HopSpec<'a> {
        HopSpec {
            sent,
            delivered,
            dropped_by_model: None,
            policy_candidates: None,
            policy_allowed: 0,
            held_at_stop: None,
            cut: 1000,
            duplicates: 0,
            reordered: 0,
            unrecorded: 0,
            reorder_allowed: false,
        }
    }

    #[test]
    fn a_clean_hop_holds() {
        let (s, d) = (set(1..=100), set(1..=100));
        let a = account(&ipc(&s, &d));
        assert_eq!((a.sent, a.delivered, a.unexplained_loss), (100, 100, 0));
        assert!(a.held);
    }

    #[test]
    fn a_missing_seq_is_unexplained_loss() {
        let s = set(1..=100);
        let d = set((1..=100).filter(|&x| x != 42));
        let a = account(&ipc(&s, &d));
        assert_eq!(a.unexplained_loss, 1);
        assert_eq!(a.delivered, 99);
        assert!(!a.held);
    }

    #[test]
    fn duplicates_and_disallowed_reordering_break_the_hop() {
        let s = set(1..=10);
        let d = set(1..=10);
        let a = account(&HopSpec {
            duplicates: 1,
            ..ipc(&s, &d)
        });
        assert_eq!(a.duplicates, 1);
        assert!(!a.held);
        let a = account(&HopSpec {
            reordered: 3,
            ..ipc(&s, &d)
        });
        assert!(!a.held);
        let a = account(&HopSpec {
            reordered: 3,
            reorder_allowed: true,
            ..ipc(&s, &d)
        });
        assert!(a.held && a.reordered == 3);
    }

    #[test]
    fn model_drops_policy_drops_and_in_flight_are_explained() {
        let sent = set(1..=100);
        let lost = set([5, 6, 7]);
        // 20 dropped by policy (as the line counted); 30 held at the stop;
        // 95.. in the final window.
        let candidates = set([20]);
        let held = set([30]);
        let delivered = set((1..=94).filter(|s| ![5, 6, 7, 20, 30].contains(s)));
        let spec = HopSpec {
            dropped_by_model: Some(&lost),
            policy_candidates: Some(&candidates),
            policy_allowed: 1,
            held_at_stop: Some(&held),
            cut: 95,
            ..ipc(&sent, &delivered)
        };
        let a = account(&spec);
        assert_eq!(a.dropped_by_model, 3);
        assert_eq!(a.dropped_by_policy, 1);
        assert_eq!(a.in_flight_at_stop, 1 + 6);
        assert_eq!(
            a.sent,
            a.delivered + a.dropped_by_model + a.dropped_by_policy
        );
        assert_eq!(a.unexplained_loss, 0);
        assert!(a.held, "{a:?}");
        // The line said it dropped none: the candidate is unexplained.
        let a = account(&HopSpec {
            policy_allowed: 0,
            ..spec
        });
        assert_eq!((a.dropped_by_policy, a.unexplained_loss), (0, 1));
        assert!(!a.held);
    }

    #[test]
    fn receiver_bitmaps_with_a_gap_and_a_duplicate_are_caught() {
        // What a receiver's SeqMap records when one sample vanished and one
        // arrived twice: one unexplained loss, one duplicate.
        let mut rx = telemetry::seqmap::SeqMap::new(1000);
        for seq in (1..=100).filter(|&x| x != 42) {
            rx.mark(seq);
        }
        rx.mark(7);
        let d = rx.dump("hop");
        let sent = set(1..=100);
        let a = account(&HopSpec {
            duplicates: d.duplicates,
            reordered: d.reordered,
            ..ipc(&sent, &d.set)
        });
        assert_eq!((a.unexplained_loss, a.duplicates, a.reordered), (1, 1, 0));
        assert!(!a.held);
    }

    #[test]
    fn phantoms_are_caught() {
        let sent = set(1..=10);
        let lost = set([3]);
        // 3 was lost by the model yet delivered; 11 was never sent.
        let delivered = set(1..=11);
        let a = account(&HopSpec {
            dropped_by_model: Some(&lost),
            ..ipc(&sent, &delivered)
        });
        assert_eq!(a.phantom, 2);
        assert!(!a.held);
    }

    #[test]
    fn difference_cut_and_max_delay() {
        let d = difference(&set(1..=10), &[&set([2, 3]), &set([9])]);
        assert_eq!(d.ranges, vec![[1, 1], [4, 8], [10, 10]]);
        // 1 kHz, 10 s run, 1.25 s window: seqs sent from 8.75 s on.
        assert_eq!(cut_seq(10.0, 1e-3, 1.25), 8751);
        assert_eq!(cut_seq(1.0, 0.2, 5.0), 1);
        let p = link::LinkParams {
            delay: link::DelayModel::Uniform {
                min_s: 0.05,
                max_s: 0.25,
                correlation: 0.3,
            },
            loss: link::LossModel::None,
            relay_period_s: Some(0.1),
            reorder: link::ReorderPolicy::DeliverAll,
            capacity: 16,
        };
        assert!((max_delay_s(&p) - 0.35).abs() < 1e-12);
    }
}
