//! `RtAlloc` installed as the global allocator. Runs without libtest
//! (`harness = false`) so no other thread allocates during the measured
//! windows and the global counters can be asserted exactly.
// Test code without libtest (`harness = false`): unwrap is the assertion.
#![allow(clippy::unwrap_used)]

use rtalloc::{PoolConfig, RtAlloc, booked_as_ipc, thread_allocs, thread_ipc_allocs};

#[global_allocator]
static ALLOC: RtAlloc = RtAlloc::new();

const BLOCKS: u32 = 256;

fn pool_lifecycle_as_global_allocator() {
    // Before reserve: System serves everything.
    let early = Box::new([1u8; 64]);
    assert!(!ALLOC.owns(early.as_ptr()));

    let report = ALLOC.reserve(&PoolConfig::uniform(BLOCKS)).unwrap();
    assert!(report.arena_bytes >= BLOCKS as usize * 2032);
    assert!(ALLOC.reserve(&PoolConfig::uniform(1)).is_err());

    // Pool hit: one allocation, from the pool, counted on this thread.
    let (s0, t0) = (ALLOC.stats(), thread_allocs());
    let boxed = Box::new([2u8; 64]);
    let d = ALLOC.stats().since(&s0);
    assert!(ALLOC.owns(boxed.as_ptr()));
    assert_eq!((d.allocs, d.pool_hits, d.fallbacks()), (1, 1, 0));
    assert_eq!(thread_allocs() - t0, 1);
    drop(boxed);
    drop(early); // a System block freed after reserve goes back to System
    let d = ALLOC.stats().since(&s0);
    assert_eq!((d.deallocs, d.pool_frees), (2, 1));

    // Exhaust the 1024-byte class (the holder is large, so it is System's).
    let mut held: Vec<Box<[u8; 1000]>> = Vec::with_capacity(BLOCKS as usize + 8);
    assert!(!ALLOC.owns(held.as_ptr().cast()));
    let s1 = ALLOC.stats();
    loop {
        let b = Box::new([3u8; 1000]);
        let pooled = ALLOC.owns(b.as_ptr());
        held.push(b);
        if !pooled {
            break;
        }
    }
    let d = ALLOC.stats().since(&s1);
    assert_eq!(
        held.len(),
        BLOCKS as usize + 1,
        "every block, then one fallback"
    );
    assert_eq!((d.pool_hits, d.fallback_exhausted), (u64::from(BLOCKS), 1));
    assert!(held.iter().all(|b| b.iter().all(|v| *v == 3)));

    // Frees are recycled: the same blocks come back.
    let mut addrs: Vec<usize> = held.iter().map(|b| b.as_ptr() as usize).collect();
    addrs.sort_unstable();
    held.clear();
    let s2 = ALLOC.stats();
    for _ in 0..BLOCKS {
        held.push(Box::new([4u8; 1000]));
    }
    let d = ALLOC.stats().since(&s2);
    assert_eq!((d.pool_hits, d.fallbacks()), (u64::from(BLOCKS), 0));
    for b in &held {
        assert!(addrs.binary_search(&(b.as_ptr() as usize)).is_ok());
    }
    held.clear();

    // Large requests bypass the pool and are counted as unpooled fallbacks.
    let s3 = ALLOC.stats();
    let big: Vec<u8> = Vec::with_capacity(100_000);
    assert!(!ALLOC.owns(big.as_ptr()));
    assert_eq!(ALLOC.stats().since(&s3).fallback_unpooled, 1);
    drop(big);

    // A growing String moves through the classes, then out to System.
    let s4 = ALLOC.stats();
    let mut text = String::new();
    for _ in 0..2000 {
        text.push('x');
    }
    let d = ALLOC.stats().since(&s4);
    assert_eq!(text.len(), 2000);
    assert!(d.reallocs >= 7, "doubling growth: {d:?}");
    assert_eq!(
        d.fallback_unpooled, 1,
        "only the step past 1024 B leaves the pool"
    );
}

/// `harness = false`: no libtest threads run beside the measured code.
/// A port books its publish's allocations as the IPC library's, once
/// however deeply the bookings nest; the thread's own stay its own.
fn publishes_are_booked_apart_from_the_threads_own() {
    let (a0, i0) = (thread_allocs(), thread_ipc_allocs());
    let outer = booked_as_ipc(|| {
        let inner = booked_as_ipc(|| Box::new([4u8; 64]));
        (inner, Box::new([5u8; 64]))
    });
    assert_eq!((thread_allocs() - a0, thread_ipc_allocs() - i0), (2, 2));
    let own = Box::new([6u8; 64]);
    assert_eq!((thread_allocs() - a0, thread_ipc_allocs() - i0), (3, 2));
    drop((outer, own));
}

fn main() {
    pool_lifecycle_as_global_allocator();
    println!("test pool_lifecycle_as_global_allocator ... ok");
    publishes_are_booked_apart_from_the_threads_own();
    println!("test publishes_are_booked_apart_from_the_threads_own ... ok");
}
