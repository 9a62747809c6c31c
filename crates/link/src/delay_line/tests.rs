use super::*;
use crate::LinkModel;
use crate::model::{DelayModel, LossModel, Verdict};
use proptest::prelude::*;

const MS: u64 = 1_000_000;

fn params(reorder: ReorderPolicy, relay_period_s: Option<f64>, capacity: usize) -> LinkParams {
    LinkParams {
        delay: DelayModel::Constant { delay_s: 0.0 },
        loss: LossModel::None,
        relay_period_s,
        reorder,
        capacity,
    }
}

/// Pushes (seq, sent_ms, due_ms) with the seq as item.
fn line(
    reorder: ReorderPolicy,
    relay_s: Option<f64>,
    samples: &[(u64, u64, u64)],
) -> DelayLine<u64> {
    let mut l = DelayLine::new(&params(reorder, relay_s, 64));
    for &(seq, sent, due) in samples {
        l.push(seq, sent * MS, due * MS, (due - sent) * MS, seq)
            .unwrap();
    }
    l
}

/// Everything released by `now_ms`, as (seq, released_at_ms).
fn drain(l: &mut DelayLine<u64>, now_ms: u64) -> Vec<(u64, u64)> {
    let mut out = Vec::new();
    while let Some(d) = l.pop_due(now_ms * MS) {
        assert_eq!(d.item, d.seq);
        assert!(d.released_at_tick_ns >= d.due_ns);
        assert!(d.released_at_tick_ns <= now_ms * MS);
        out.push((d.seq, d.released_at_tick_ns / MS));
    }
    out
}

/// seq 0 sent at 0 with 100 ms delay is overtaken by seq 1 sent at 10 with 40 ms.
const OVERTAKE: &[(u64, u64, u64)] = &[(0, 0, 100), (1, 10, 50), (2, 20, 120)];

#[test]
fn deliver_all_reorders() {
    let mut l = line(ReorderPolicy::DeliverAll, None, OVERTAKE);
    assert_eq!(l.next_due_ns(), Some(50 * MS));
    assert_eq!(drain(&mut l, 49), vec![]);
    assert_eq!(drain(&mut l, 50), vec![(1, 50)]);
    assert_eq!(l.next_due_ns(), Some(100 * MS));
    assert_eq!(drain(&mut l, 200), vec![(0, 100), (2, 120)]);
    assert_eq!(l.next_due_ns(), None);
    let s = l.stats();
    assert_eq!((s.pushed, s.delivered, s.in_flight), (3, 3, 0));
}

#[test]
fn deliver_all_ties_go_by_seq() {
    let mut l = line(
        ReorderPolicy::DeliverAll,
        None,
        &[(5, 0, 30), (3, 0, 30), (4, 0, 10)],
    );
    assert_eq!(drain(&mut l, 30), vec![(4, 10), (3, 30), (5, 30)]);
}

#[test]
fn drop_late_drops_and_counts() {
    let mut l = line(ReorderPolicy::DropLate, None, OVERTAKE);
    assert_eq!(drain(&mut l, 99), vec![(1, 50)]);
    assert_eq!(l.stats().dropped_late, 0, "not due yet, so not dropped yet");
    assert_eq!(drain(&mut l, 200), vec![(2, 120)]);
    let s = l.stats();
    assert_eq!((s.delivered, s.dropped_late, s.in_flight), (2, 1, 0));
    assert!(s.is_balanced());
}

#[test]
fn fifo_holds_newer_behind_older() {
    let mut l = line(ReorderPolicy::Fifo, None, OVERTAKE);
    assert_eq!(l.next_due_ns(), Some(100 * MS));
    assert_eq!(drain(&mut l, 99), vec![]);
    assert_eq!(drain(&mut l, 100), vec![(0, 100), (1, 100)]);
    assert_eq!(l.next_due_ns(), Some(120 * MS));
    assert_eq!(drain(&mut l, 500), vec![(2, 120)]);
    assert_eq!(l.stats().delivered, 3);
}

#[test]
fn fifo_release_time_is_max_of_due_and_previous_release() {
    // A late pop releases the held one at the slow one's release time, not its own due.
    let mut l = line(ReorderPolicy::Fifo, None, &[(0, 0, 100), (1, 10, 20)]);
    let got = drain(&mut l, 300);
    assert_eq!(got, vec![(0, 100), (1, 100)]);
}

#[test]
fn relay_quantises_to_ticks() {
    let mut l = line(
        ReorderPolicy::DeliverAll,
        Some(0.1),
        &[(0, 0, 100), (1, 50, 101)],
    );
    // Due exactly on a tick goes at that tick; 1 ns later waits for the next.
    assert_eq!(l.next_due_ns(), Some(100 * MS));
    assert_eq!(drain(&mut l, 100), vec![(0, 100)]);
    assert_eq!(l.next_due_ns(), Some(200 * MS));
    assert_eq!(drain(&mut l, 199), vec![]);
    assert_eq!(drain(&mut l, 200), vec![(1, 200)]);
}

#[test]
fn relay_forwards_only_the_newest_per_tick() {
    let samples = &[(0, 0, 10), (1, 1, 20), (2, 2, 30), (3, 3, 150)];
    let mut l = line(ReorderPolicy::DeliverAll, Some(0.1), samples);
    assert_eq!(drain(&mut l, 100), vec![(2, 100)]);
    assert_eq!(l.stats().superseded, 2);
    assert_eq!(drain(&mut l, 200), vec![(3, 200)]);
    let s = l.stats();
    assert_eq!((s.delivered, s.superseded, s.in_flight), (2, 2, 0));
}

#[test]
fn relay_serves_one_sample_per_tick_when_polled_late() {
    let samples = &[(0, 0, 50), (1, 60, 150), (2, 70, 160)];
    let mut l = line(ReorderPolicy::DeliverAll, Some(0.1), samples);
    // Polled only at 1 s: each tick is still served in turn.
    assert_eq!(drain(&mut l, 1000), vec![(0, 100), (2, 200)]);
    assert_eq!(l.stats().superseded, 1);
    // A sample arriving after its tick was served waits for the next tick.
    l.push(3, 900 * MS, 190 * MS, 0, 3).unwrap();
    assert_eq!(l.next_due_ns(), Some(300 * MS));
    assert_eq!(drain(&mut l, 1000), vec![(3, 300)]);
}

#[test]
fn relay_newest_due_is_by_seq_not_arrival() {
    // seq 1 arrives first (due 20) but seq 0 (due 90) is the older sample:
    // the relay forwards seq 1 and supersedes seq 0.
    let mut l = line(
        ReorderPolicy::DeliverAll,
        Some(0.1),
        &[(0, 0, 90), (1, 10, 20)],
    );
    assert_eq!(drain(&mut l, 100), vec![(1, 100)]);
    assert_eq!(l.stats().superseded, 1);
}

#[test]
fn relay_with_drop_late() {
    // seq 1 released at tick 100; seq 0 due 150 arrives late -> dropped at tick 200.
    let mut l = line(
        ReorderPolicy::DropLate,
        Some(0.1),
        &[(0, 0, 150), (1, 10, 50)],
    );
    assert_eq!(drain(&mut l, 1000), vec![(1, 100)]);
    let s = l.stats();
    assert_eq!((s.delivered, s.dropped_late, s.superseded), (1, 1, 0));
}

#[test]
fn relay_with_fifo_waits_for_older() {
    // seq 1 (due 50) is held by seq 0 (due 150): nothing at tick 100, then
    // both due at tick 200 -> seq 1 forwarded, seq 0 superseded.
    let mut l = line(
        ReorderPolicy::Fifo,
        Some(0.1),
        &[(0, 0, 150), (1, 10, 50), (2, 20, 250)],
    );
    assert_eq!(l.next_due_ns(), Some(200 * MS));
    assert_eq!(drain(&mut l, 199), vec![]);
    assert_eq!(drain(&mut l, 1000), vec![(1, 200), (2, 300)]);
    assert_eq!(l.stats().superseded, 1);
}

#[test]
fn overflow_refuses_and_counts() {
    let mut l: DelayLine<u32> = DelayLine::new(&params(ReorderPolicy::DeliverAll, None, 2));
    let reserved = l.held.capacity();
    assert_eq!(l.push(0, 0, 10, 10, 7), Ok(()));
    assert_eq!(l.push(1, 0, 10, 10, 8), Ok(()));
    assert_eq!(l.push(2, 0, 10, 10, 9), Err(9));
    assert_eq!(l.len(), 2);
    assert_eq!(l.held.capacity(), reserved);
    let s = l.stats();
    assert_eq!((s.pushed, s.overflow, s.in_flight), (3, 1, 2));
    assert!(s.is_balanced());
    // Room again after a release.
    assert_eq!(l.pop_due(10).map(|d| d.item), Some(7));
    assert_eq!(l.push(3, 0, 10, 10, 10), Ok(()));
}

#[test]
fn record_lost_counts_towards_sent() {
    let mut l: DelayLine<u8> = DelayLine::new(&params(ReorderPolicy::DeliverAll, None, 4));
    l.record_lost();
    l.push(1, 0, 0, 0, 0).unwrap();
    let s = l.stats();
    assert_eq!((s.lost_by_model, s.pushed, s.sent()), (1, 1, 2));
}

#[test]
fn model_and_line_together_are_deterministic() {
    let p = LinkParams {
        delay: DelayModel::Uniform {
            min_s: 0.01,
            max_s: 0.3,
            correlation: 0.2,
        },
        loss: LossModel::Bernoulli { p: 0.1 },
        relay_period_s: Some(0.1),
        reorder: ReorderPolicy::DeliverAll,
        capacity: 600,
    };
    let run = |seed| {
        let mut m = LinkModel::new(&p, seed, 1).unwrap();
        let mut l: DelayLine<u64> = DelayLine::new(&p);
        let mut out = Vec::new();
        for k in 0..5000u64 {
            let t_ns = k * MS;
            match m.on_send(k, t_ns) {
                Verdict::Deliver {
                    at_ns,
                    requested_delay_ns,
                } => l.push(k, t_ns, at_ns, requested_delay_ns, k).unwrap(),
                Verdict::Lost => l.record_lost(),
            }
            while let Some(d) = l.pop_due(t_ns) {
                out.push((d.seq, d.released_at_tick_ns));
            }
        }
        (out, l.stats())
    };
    let (a, sa) = run(3);
    assert_eq!((a.clone(), sa), run(3));
    assert_ne!(a, run(4).0);
    // One release per 100 ms tick over 5 s (the link is never idle that long).
    assert!(a.len() >= 48 && a.len() <= 50, "{}", a.len());
    assert!(sa.superseded > 3000 && sa.is_balanced() && sa.sent() == 5000);
}

#[derive(Debug, Clone)]
enum Op {
    /// Advance the clock, then push with this delay.
    Push {
        gap_ns: u64,
        delay_ns: u64,
    },
    /// Advance the clock, then pop everything due.
    Pop {
        gap_ns: u64,
    },
    Lost,
}

fn op() -> impl Strategy<Value = Op> {
    prop_oneof![
        4 => (0u64..20 * MS, 0u64..300 * MS).prop_map(|(gap_ns, delay_ns)| Op::Push { gap_ns, delay_ns }),
        2 => (0u64..150 * MS).prop_map(|gap_ns| Op::Pop { gap_ns }),
        1 => Just(Op::Lost),
    ]
}

fn policy() -> impl Strategy<Value = ReorderPolicy> {
    prop_oneof![
        Just(ReorderPolicy::DeliverAll),
        Just(ReorderPolicy::DropLate),
        Just(ReorderPolicy::Fifo),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    #[test]
    fn accounting_and_ordering_hold(
        reorder in policy(),
        relay_ms in prop_oneof![Just(None), (1u64..200).prop_map(Some)],
        capacity in 1usize..40,
        ops in prop::collection::vec(op(), 1..300),
    ) {
        let relay_s = relay_ms.map(|ms| ms as f64 * 1e-3);
        let mut l: DelayLine<u64> = DelayLine::new(&params(reorder, relay_s, capacity));
        let reserved = l.held.capacity();
        let (mut now_ns, mut seq, mut sent) = (0u64, 0u64, 0u64);
        let mut released: Vec<Delivery<u64>> = Vec::new();
        let check_stats = |l: &DelayLine<u64>, sent: u64| {
            let s = l.stats();
            prop_assert!(s.is_balanced(), "{s:?}");
            prop_assert_eq!(s.sent(), sent);
            prop_assert!(l.len() <= capacity);
            prop_assert_eq!(l.held.capacity(), reserved, "storage grew");
            Ok(())
        };
        let pop_all = |l: &mut DelayLine<u64>, now_ns: u64, released: &mut Vec<Delivery<u64>>| {
            while let Some(d) = l.pop_due(now_ns) {
                released.push(d);
            }
            // Nothing left that is due now.
            prop_assert!(l.next_due_ns().is_none_or(|t| t > now_ns));
            Ok(())
        };
        for op in ops {
            match op {
                Op::Push { gap_ns, delay_ns } => {
                    now_ns += gap_ns;
                    let pushed = l.push(seq, now_ns, now_ns + delay_ns, delay_ns, seq);
                    prop_assert_eq!(pushed.is_err(), l.len() == capacity && pushed == Err(seq));
                    seq += 1;
                    sent += 1;
                }
                Op::Pop { gap_ns } => {
                    now_ns += gap_ns;
                    pop_all(&mut l, now_ns, &mut released)?;
                }
                Op::Lost => {
                    l.record_lost();
                    seq += 1;
                    sent += 1;
                }
            }
            check_stats(&l, sent)?;
        }
        // Drain completely.
        pop_all(&mut l, u64::MAX / 2, &mut released)?;
        check_stats(&l, sent)?;
        prop_assert_eq!(l.stats().in_flight, 0);
        prop_assert_eq!(l.stats().delivered, released.len() as u64);

        for d in &released {
            prop_assert_eq!(d.item, d.seq);
            prop_assert_eq!(d.due_ns, d.sent_ns + d.requested_delay_ns);
            prop_assert!(d.released_at_tick_ns >= d.due_ns);
            if let Some(p_ms) = relay_ms {
                prop_assert_eq!(d.released_at_tick_ns % (p_ms * MS), 0);
            }
        }
        for w in released.windows(2) {
            // Schedules never run backwards; relay ticks are never reused.
            prop_assert!(w[1].released_at_tick_ns >= w[0].released_at_tick_ns);
            if relay_ms.is_some() {
                prop_assert!(w[1].released_at_tick_ns > w[0].released_at_tick_ns);
            }
            if reorder != ReorderPolicy::DeliverAll {
                prop_assert!(w[1].seq > w[0].seq, "{:?} then {:?}", w[0].seq, w[1].seq);
            }
        }
        let s = l.stats();
        if relay_ms.is_none() {
            prop_assert_eq!(s.superseded, 0);
            if reorder != ReorderPolicy::DropLate {
                // Without relay or DropLate nothing accepted is ever discarded.
                prop_assert_eq!(s.delivered, s.pushed - s.overflow);
            }
        }
        if reorder != ReorderPolicy::DropLate {
            prop_assert_eq!(s.dropped_late, 0);
        }
    }
}
