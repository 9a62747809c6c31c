//! Proves the real-time paths do not allocate: the global `RtAlloc` counts
//! allocation events per thread, so only the measuring thread's allocations
//! are counted (other harness threads may allocate freely meanwhile).

use rt::{IntervalRecorder, LatencyHistogram, OverrunPolicy, PeriodicTimer};

// Never reserved: every request goes on to `System`, only counted.
#[global_allocator]
static ALLOC: rtalloc::RtAlloc = rtalloc::RtAlloc::new();

/// Allocation events (alloc, alloc_zeroed, realloc) made by this thread
/// while running `f`.
fn allocations_in(f: impl FnOnce()) -> u64 {
    let before = rtalloc::thread_allocs();
    f();
    rtalloc::thread_allocs() - before
}

#[test]
fn the_counter_sees_allocations() {
    // Guards against a vacuous pass: an allocation in the measured window must be counted.
    let n = allocations_in(|| {
        std::hint::black_box(vec![1u8; 64]);
    });
    assert!(n >= 1);
}

#[test]
fn record_100k_values_allocates_nothing() {
    let mut h = LatencyHistogram::new("alloc", 1_000_000).unwrap();
    let mut r = IntervalRecorder::new("alloc", 1_000_000).unwrap();
    let n = allocations_in(|| {
        for i in 0..100_000u64 {
            // Spread over the range, including saturating values.
            let v = i.wrapping_mul(2_654_435_761) % 2_000_000;
            h.record(v);
            r.record(v);
            if i % 10_000 == 0 {
                std::hint::black_box(r.take_interval().count());
            }
        }
    });
    assert_eq!(n, 0, "allocations during record loop");
    assert_eq!(h.count(), 100_000);
    assert!(h.saturated() > 0);
    assert_eq!(r.cumulative().count(), 100_000);
}

#[test]
fn timer_wait_allocates_nothing() {
    let mut t = PeriodicTimer::new(200_000, OverrunPolicy::Skip);
    let mut ticks = 0;
    let n = allocations_in(|| {
        for _ in 0..50 {
            ticks += std::hint::black_box(t.wait()).cycle;
        }
    });
    assert_eq!(n, 0, "allocations in PeriodicTimer::wait");
    assert_eq!(ticks, (0..50).sum::<u64>());
}
