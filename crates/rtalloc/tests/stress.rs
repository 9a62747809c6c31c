//! 4 threads × 100k alloc/free through the global `RtAlloc`, with a pool
//! small enough that classes run dry and System fallbacks interleave.
// Test code without libtest (`harness = false`): unwrap is the assertion.
#![allow(clippy::unwrap_used)]

use std::alloc::{Layout, alloc, dealloc};
use std::sync::{Arc, Barrier};

use rtalloc::{CLASS_COUNT, PoolConfig, RtAlloc, thread_allocs};

#[global_allocator]
static ALLOC: RtAlloc = RtAlloc::new();

const THREADS: usize = 4;
const OPS: usize = 100_000;
const LIVE: usize = 64;

struct Block {
    ptr: *mut u8,
    layout: Layout,
    tag: u8,
}

fn xorshift(s: &mut u64) -> u64 {
    *s ^= *s << 13;
    *s ^= *s >> 7;
    *s ^= *s << 17;
    *s
}

/// Returns (allocation events on this thread, pooled allocations seen).
fn worker(id: usize, start: &Barrier) -> (u64, u64) {
    let mut rng = 0x9E37_79B9_7F4A_7C15u64 ^ (id as u64 + 1);
    let mut live: Vec<Block> = Vec::with_capacity(LIVE);
    start.wait();
    let before = thread_allocs();
    let mut pooled = 0;
    for op in 0..OPS {
        if live.len() == LIVE {
            let victim = live.swap_remove((xorshift(&mut rng) % LIVE as u64) as usize);
            check_and_free(victim);
        }
        // Mostly poolable sizes, some large ones through System.
        let r = xorshift(&mut rng);
        let size = if r.is_multiple_of(16) {
            2048
        } else {
            1 + (r >> 8) as usize % 1024
        };
        let align = 1 << ((r >> 20) % 5); // 1..=16
        let layout = Layout::from_size_align(size, align).unwrap();
        let ptr = unsafe { alloc(layout) };
        assert!(!ptr.is_null());
        assert_eq!(ptr as usize % align, 0);
        pooled += u64::from(ALLOC.owns(ptr));
        let tag = (id * 64 + op % 64) as u8;
        unsafe { ptr.write_bytes(tag, size) };
        live.push(Block { ptr, layout, tag });
    }
    let allocs = thread_allocs() - before;
    for b in live.drain(..) {
        check_and_free(b);
    }
    (allocs, pooled)
}

fn check_and_free(b: Block) {
    // Another thread writing into this block (a block handed out twice)
    // would break the pattern.
    let bytes = unsafe { std::slice::from_raw_parts(b.ptr, b.layout.size()) };
    assert!(bytes.iter().all(|v| *v == b.tag), "block corrupted");
    unsafe { dealloc(b.ptr, b.layout) };
}

fn four_threads_hammer_the_pool() {
    // ~36 live blocks per class on average: some classes run dry at times.
    ALLOC.reserve(&PoolConfig::uniform(40)).unwrap();
    let barrier = Arc::new(Barrier::new(THREADS));
    let s0 = ALLOC.stats();
    let handles: Vec<_> = (0..THREADS)
        .map(|id| {
            let b = Arc::clone(&barrier);
            std::thread::spawn(move || worker(id, &b))
        })
        .collect();
    // A fixed array, not a Vec: nothing allocated in the window may outlive it.
    let mut results = [(0u64, 0u64); THREADS];
    for (r, h) in results.iter_mut().zip(handles) {
        *r = h.join().unwrap();
    }
    let d = ALLOC.stats().since(&s0);

    for (allocs, pooled) in &results {
        assert_eq!(*allocs, OPS as u64, "the loop allocates once per op");
        assert!(*pooled > 0);
    }
    let pooled: u64 = results.iter().map(|r| r.1).sum();
    assert!(d.allocs >= (THREADS * OPS) as u64);
    assert!(d.pool_hits >= pooled);
    assert!(
        d.fallback_exhausted > 0,
        "the small pool ran dry sometimes: {d:?}"
    );
    assert!(d.fallback_unpooled >= (THREADS * OPS / 32) as u64);
    // Every allocation is either a pool hit or a fallback.
    assert_eq!(
        d.pool_hits + d.fallbacks(),
        d.allocs + d.reallocs - d.realloc_in_place
    );
    assert_eq!(d.allocs, d.deallocs, "all freed, threads included: {d:?}");
    assert_eq!(ALLOC.stats().pool_in_use(), s0.pool_in_use());

    // Free lists are intact: draining yields exactly the free blocks, once each.
    let capacity: usize = ALLOC.capacity().iter().sum();
    let in_use = ALLOC.stats().pool_in_use() as usize;
    let mut drained: Vec<(usize, Layout)> = Vec::with_capacity(capacity + CLASS_COUNT);
    assert!(!ALLOC.owns(drained.as_ptr().cast()));
    for class in 0..CLASS_COUNT {
        let layout = Layout::from_size_align(rtalloc::class_size(class), 8).unwrap();
        loop {
            let p = unsafe { alloc(layout) };
            let owned = ALLOC.owns(p);
            drained.push((p as usize, layout));
            if !owned {
                break;
            }
        }
    }
    let pool_blocks = drained
        .iter()
        .filter(|(p, _)| ALLOC.owns(*p as *const u8))
        .count();
    assert_eq!(pool_blocks + in_use, capacity);
    let mut addrs: Vec<usize> = drained.iter().map(|(p, _)| *p).collect();
    addrs.sort_unstable();
    addrs.dedup();
    assert_eq!(addrs.len(), drained.len(), "no block handed out twice");
    for (p, layout) in drained {
        unsafe { dealloc(p as *mut u8, layout) };
    }
}

/// `harness = false`: no libtest threads run beside the measured code.
fn main() {
    four_threads_hammer_the_pool();
    println!("test four_threads_hammer_the_pool ... ok");
}
