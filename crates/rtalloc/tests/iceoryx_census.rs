//! Which heap allocations does iceoryx2 0.10 make per sample?
//!
//! The global `RtAlloc` (pool reserved) counts the allocations and
//! deallocations of each phase: `loan_uninit`, `write_payload`, `send`,
//! `receive`, drop of the received sample. The binary runs without libtest
//! (`harness = false`), so no other thread allocates or frees during a phase
//! and the global counters (deallocations, bytes, pool hits and frees) are the
//! phase's own; `thread_allocs` confirms the allocations are this thread's.
// Test code without libtest (`harness = false`): unwrap is the assertion.
#![allow(clippy::unwrap_used)]

use rtalloc::{AllocStats, PoolConfig, RtAlloc, thread_allocs};

use protocol::{
    CommandSample, Hop, ServiceQos, TestNamespace, make_node, open_publisher, open_subscriber,
};

#[global_allocator]
static ALLOC: RtAlloc = RtAlloc::new();

/// What one phase did.
#[derive(Debug, Clone, Copy)]
struct Phase {
    /// Global counters, after minus before.
    d: AllocStats,
    /// Allocation events (alloc, alloc_zeroed, realloc) of this thread.
    thread: u64,
}

impl Phase {
    /// Allocation events on this thread, checked against the global count
    /// (no other thread may allocate while a phase runs).
    fn allocs(&self) -> u64 {
        assert_eq!(
            self.thread,
            self.d.allocs + self.d.reallocs,
            "allocations of another thread in the window: {self:?}"
        );
        self.thread
    }

    fn summary(&self) -> String {
        let d = &self.d;
        format!(
            "{} alloc(s) of {} B ({} from the pool), {} free(s) ({} to the pool)",
            self.thread, d.bytes_allocated, d.pool_hits, d.deallocs, d.pool_frees
        )
    }
}

/// The result of `f` and what it allocated and freed.
fn record<R>(f: impl FnOnce() -> R) -> (R, Phase) {
    let (s0, t0) = (ALLOC.stats(), thread_allocs());
    let r = f();
    let (s1, t1) = (ALLOC.stats(), thread_allocs());
    let phase = Phase {
        d: s1.since(&s0),
        thread: t1 - t0,
    };
    (r, phase)
}

fn one_small_allocation_per_loan_none_in_send_or_receive() {
    ALLOC.reserve(&PoolConfig::default()).unwrap();

    // Dropped last: removes the namespace's files and fails if any is left.
    let ns = TestNamespace::new(format!("tp_rtalloc_census_{}", std::process::id()));
    let node = make_node(&ns, "census").unwrap();
    let hop = Hop::MasterToShim.service();
    let publisher = open_publisher::<CommandSample>(&node, &ns, hop, &ServiceQos::DATA).unwrap();
    let subscriber = open_subscriber::<CommandSample>(&node, &ns, hop, &ServiceQos::DATA).unwrap();

    // Warm up: connections and lazily created state settle on first use.
    for seq in 0..100 {
        let s = publisher.loan_uninit().unwrap();
        s.write_payload(CommandSample {
            seq,
            ..Default::default()
        })
        .send()
        .unwrap();
        while subscriber.receive().unwrap().is_some() {}
    }

    for seq in 100..110 {
        let (uninit, loan) = record(|| publisher.loan_uninit().unwrap());
        let (sample, write) = record(|| {
            uninit.write_payload(CommandSample {
                seq,
                ..Default::default()
            })
        });
        let (_, send) = record(|| sample.send().unwrap());
        let (received, recv) = record(|| subscriber.receive().unwrap());
        assert_eq!(received.as_ref().map(|s| s.payload().seq), Some(seq));
        let (_, dropped) = record(|| drop(received));

        if seq == 100 {
            eprintln!(
                "iceoryx2 census: loan_uninit {}; write_payload {}; send {}; receive {}; \
                 drop(sample) {}",
                loan.summary(),
                write.summary(),
                send.summary(),
                recv.summary(),
                dropped.summary()
            );
        }
        assert_eq!(loan.allocs(), 1, "exactly one allocation per loan_uninit");
        assert_eq!(loan.d.reallocs, 0, "a fresh allocation, not a realloc");
        // Size from the byte counter; the alignment is not counted, but a pool
        // hit means `class_for(size, align)` found a class for both.
        let size = loan.d.bytes_allocated;
        assert!(
            size <= rtalloc::MAX_BLOCK as u64 && loan.d.pool_hits == 1 && loan.d.fallbacks() == 0,
            "the loan's allocation ({size} B) fits an RtAlloc class: {loan:?}"
        );
        assert_eq!(loan.d.deallocs, 0);
        assert_eq!(write.allocs(), 0);
        assert_eq!(send.allocs(), 0, "send does not allocate");
        assert_eq!(
            (send.d.deallocs, send.d.pool_frees),
            (1, 1),
            "send releases the loan's (pool) allocation"
        );
        assert_eq!(recv.allocs(), 0, "receive does not allocate");
        assert_eq!(recv.d.deallocs, 0);
        assert_eq!(dropped.allocs(), 0);
        assert_eq!(dropped.d.deallocs, 0);
    }
}

/// `harness = false`: no libtest threads run beside the measured code.
fn main() {
    one_small_allocation_per_loan_none_in_send_or_receive();
    println!("test one_small_allocation_per_loan_none_in_send_or_receive ... ok");
}
