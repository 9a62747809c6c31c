//! Proves the real-time paths do not allocate: a counting global allocator counts allocations
//! made by the armed thread only (other harness threads may allocate freely meanwhile).

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use rt::{IntervalRecorder, LatencyHistogram, OverrunPolicy, PeriodicTimer};

struct Counting;

thread_local! {
    // Per thread, so tests running in parallel cannot see each other's allocations.
    static ARMED: Cell<bool> = const { Cell::new(false) };
    static ALLOCS: Cell<u64> = const { Cell::new(0) };
}

fn note() {
    // try_with: the thread-locals may already be gone during thread teardown.
    if ARMED.try_with(|a| a.get()).unwrap_or(false) {
        let _ = ALLOCS.try_with(|n| n.set(n.get() + 1));
    }
}

// SAFETY: forwards to the system allocator unchanged; only counts.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        note();
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        note();
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        note();
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Allocations made by this thread while running `f`.
fn allocations_in(f: impl FnOnce()) -> u64 {
    let before = ALLOCS.with(Cell::get);
    ARMED.with(|a| a.set(true));
    f();
    ARMED.with(|a| a.set(false));
    ALLOCS.with(Cell::get) - before
}

#[test]
fn the_counter_sees_allocations() {
    // Guards against a vacuous pass: an allocation in the armed window must be counted.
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
