//! One contract, every implementation: the in-memory ports the loop's unit
//! tests and benchmarks use and the iceoryx2 ports the processes use pass
//! the same suite (order, empty, interleaving, safe overflow), so what the
//! unit tests show about the loop holds over iceoryx2.

#![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test

use protocol::{CommandSample, Hop, ServiceQos, TestNamespace, make_node};
use runtime::iox;
use runtime::mem::channel;
use runtime::port::{Inbox, Outbox};

fn sample(seq: u64) -> CommandSample {
    CommandSample {
        seq,
        t_send_ns: seq * 1_000,
        x_m_rad: seq as f64 * 1e-3,
        pc_mode: 1,
        ..Default::default()
    }
}

fn drain<I: Inbox<CommandSample>>(rx: &mut I) -> Vec<u64> {
    let mut v = Vec::new();
    while let Some(s) = rx.receive().unwrap() {
        assert_eq!(s, sample(s.seq), "payload changed in transit");
        v.push(s.seq);
    }
    v
}

/// The suite. `cap`: the receiver's buffer, beyond which the oldest sample
/// is dropped and the publisher never blocks.
fn suite<O: Outbox<CommandSample>, I: Inbox<CommandSample>>(
    what: &str,
    tx: &mut O,
    rx: &mut I,
    cap: usize,
) {
    tx.connect();
    rx.connect();
    assert_eq!(rx.receive().unwrap(), None, "{what}: empty at first");
    for s in 1..=5 {
        assert!(tx.publish(sample(s)), "{what}: publish");
    }
    assert_eq!(drain(rx), [1, 2, 3, 4, 5], "{what}: in order, none lost");
    assert_eq!(rx.receive().unwrap(), None, "{what}: empty after a drain");
    // Interleaved.
    for s in 6..=20 {
        assert!(tx.publish(sample(s)));
        if s % 3 == 0 {
            let got = drain(rx);
            assert!(
                !got.is_empty() && got.windows(2).all(|w| w[1] == w[0] + 1),
                "{what}: {got:?}"
            );
        }
    }
    drain(rx);
    // Safe overflow: a full buffer drops its oldest, the publisher goes on.
    let n = cap as u64 + 10;
    for s in 100..100 + n {
        assert!(
            tx.publish(sample(s)),
            "{what}: a full receiver must not refuse"
        );
    }
    let got = drain(rx);
    assert_eq!(got.len(), cap, "{what}: the buffer holds {cap}");
    assert_eq!(
        got.first(),
        Some(&(100 + 10)),
        "{what}: the oldest were dropped"
    );
    assert_eq!(got.last(), Some(&(100 + n - 1)));
}

#[test]
fn in_memory_ports_pass_the_suite() {
    let cap = ServiceQos::DATA.buffer_size;
    let (mut tx, mut rx) = channel::<CommandSample>(cap);
    suite("mem", &mut tx, &mut rx, cap);
}

#[test]
fn iceoryx2_ports_pass_the_suite() {
    let ns = TestNamespace::new(format!("t{}_ports", std::process::id()));
    {
        let node = make_node(&ns, "conformance").unwrap();
        let mut tx = iox::outbox::<CommandSample>(&node, &ns, Hop::MasterToShim).unwrap();
        let mut rx = iox::inbox::<CommandSample>(&node, &ns, Hop::MasterToShim).unwrap();
        suite("iceoryx2", &mut tx, &mut rx, ServiceQos::DATA.buffer_size);
    }
}
