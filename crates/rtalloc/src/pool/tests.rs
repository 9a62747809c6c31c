//! Tests on a private (non-global) instance, so they are deterministic even
//! while the test harness allocates on other threads.

use super::*;

fn l(size: usize, align: usize) -> Layout {
    Layout::from_size_align(size, align).unwrap()
}

#[test]
fn class_selection() {
    assert_eq!(class_for(1, 1), Some(0));
    assert_eq!(class_for(16, 8), Some(0));
    assert_eq!(class_for(17, 8), Some(1));
    assert_eq!(class_for(48, 16), Some(2));
    assert_eq!(class_for(1024, 8), Some(6));
    assert_eq!(class_for(1025, 8), None);
    assert_eq!(class_for(8, 64), Some(2), "alignment picks a larger class");
    assert_eq!(class_for(8, 4096), None);
    assert_eq!(MAX_BLOCK, 1024);
}

#[test]
fn before_reserve_everything_goes_to_system() {
    let a = RtAlloc::new();
    let p = unsafe { a.alloc(l(32, 8)) };
    assert!(!p.is_null() && !a.owns(p));
    unsafe { a.dealloc(p, l(32, 8)) };
    let s = a.stats();
    assert_eq!(
        (s.allocs, s.deallocs, s.fallback_unpooled, s.pool_hits),
        (1, 1, 1, 0)
    );
}

#[test]
fn reserve_once_and_serve_aligned_blocks() {
    let a = RtAlloc::new();
    let r = a.reserve(&PoolConfig::uniform(8)).unwrap();
    assert_eq!(r.arena_bytes % PAGE, 0);
    assert!(r.arena_bytes >= 8 * (16 + 32 + 64 + 128 + 256 + 512 + 1024));
    assert_eq!(
        a.reserve(&PoolConfig::uniform(8)),
        Err(ReserveError::AlreadyReserved)
    );
    assert_eq!(a.capacity(), [8; CLASS_COUNT]);
    for (size, align) in [(1, 1), (24, 8), (100, 16), (8, 64), (1000, 8)] {
        let p = unsafe { a.alloc(l(size, align)) };
        assert!(a.owns(p), "size {size} align {align}");
        assert_eq!(p as usize % align.max(MIN_BLOCK), 0);
        unsafe { a.dealloc(p, l(size, align)) };
    }
    let s = a.stats();
    assert_eq!((s.pool_hits, s.pool_frees, s.fallbacks()), (5, 5, 0));
}

#[test]
fn exhaustion_falls_back_and_frees_recycle() {
    let a = RtAlloc::new();
    a.reserve(&PoolConfig::uniform(4)).unwrap();
    let lay = l(64, 8);
    let blocks: Vec<_> = (0..4).map(|_| unsafe { a.alloc(lay) }).collect();
    assert!(blocks.iter().all(|p| a.owns(*p)));
    let mut sorted = blocks.clone();
    sorted.sort();
    sorted.dedup();
    assert_eq!(sorted.len(), 4, "distinct blocks");
    let extra = unsafe { a.alloc(lay) };
    assert!(!extra.is_null() && !a.owns(extra));
    assert_eq!(a.stats().fallback_exhausted, 1);
    // Other classes are unaffected by one class running dry.
    let other = unsafe { a.alloc(l(128, 8)) };
    assert!(a.owns(other));
    unsafe {
        a.dealloc(other, l(128, 8));
        a.dealloc(extra, lay);
        for p in &blocks {
            a.dealloc(*p, lay);
        }
    }
    let again: Vec<_> = (0..4).map(|_| unsafe { a.alloc(lay) }).collect();
    for p in &again {
        assert!(blocks.contains(p), "recycled block");
    }
    let s = a.stats();
    assert_eq!(s.pool_in_use(), 4);
    assert_eq!(s.fallback_exhausted, 1);
}

#[test]
fn large_and_zeroed() {
    let a = RtAlloc::new();
    a.reserve(&PoolConfig::uniform(2)).unwrap();
    let big = unsafe { a.alloc(l(4096, 8)) };
    assert!(!a.owns(big));
    unsafe { a.dealloc(big, l(4096, 8)) };
    // Dirty a block, free it, then get it back zeroed.
    let p = unsafe { a.alloc(l(256, 8)) };
    unsafe {
        ptr::write_bytes(p, 0xAB, 256);
        a.dealloc(p, l(256, 8));
    }
    let z = unsafe { a.alloc_zeroed(l(200, 8)) };
    assert_eq!(z, p);
    let zs = unsafe { core::slice::from_raw_parts(z, 200) };
    assert!(zs.iter().all(|b| *b == 0));
    assert_eq!(a.stats().fallback_unpooled, 1);
}

#[test]
fn realloc_in_place_grow_and_cross_boundaries() {
    let a = RtAlloc::new();
    a.reserve(&PoolConfig::uniform(4)).unwrap();
    unsafe {
        let p = a.alloc(l(20, 8)); // 32-byte class
        ptr::write_bytes(p, 7, 20);
        let q = a.realloc(p, l(20, 8), 30);
        assert_eq!(q, p, "still fits its block");
        let r = a.realloc(q, l(30, 8), 500); // to the 512 class
        assert!(a.owns(r) && r != q);
        assert!(core::slice::from_raw_parts(r, 20).iter().all(|b| *b == 7));
        let s = a.realloc(r, l(500, 8), 10_000); // out to System
        assert!(!a.owns(s));
        assert!(core::slice::from_raw_parts(s, 20).iter().all(|b| *b == 7));
        let t = a.realloc(s, l(10_000, 8), 64); // back into the pool
        assert!(a.owns(t));
        assert!(core::slice::from_raw_parts(t, 20).iter().all(|b| *b == 7));
        a.dealloc(t, l(64, 8));
    }
    let s = a.stats();
    assert_eq!(s.reallocs, 4);
    assert_eq!(s.realloc_in_place, 1);
    assert_eq!(s.pool_in_use(), 0);
    assert_eq!(s.fallback_unpooled, 1);
}

#[test]
fn too_many_blocks_is_an_error_and_leaves_it_unreserved() {
    let a = RtAlloc::new();
    let mut cfg = PoolConfig::uniform(1);
    cfg.blocks[3] = u32::MAX;
    assert_eq!(
        a.reserve(&cfg),
        Err(ReserveError::TooManyBlocks {
            class: 3,
            blocks: u32::MAX
        })
    );
    assert!(!a.is_reserved());
    assert!(a.reserve(&PoolConfig::uniform(1)).is_ok());
}

#[test]
fn bytes_per_class_config() {
    let c = PoolConfig::bytes_per_class(64 * 1024);
    assert_eq!(c.blocks[0], 4096);
    assert_eq!(c.blocks[6], 64);
}

#[test]
fn thread_counter_counts_this_thread_only() {
    let a = RtAlloc::new();
    let before = crate::thread_allocs();
    unsafe {
        let p = a.alloc(l(16, 8));
        let p = a.realloc(p, l(16, 8), 8);
        a.dealloc(p, l(8, 8));
    }
    // alloc + realloc; dealloc is not an allocation.
    assert_eq!(crate::thread_allocs() - before, 2);
    let other = std::thread::spawn(crate::thread_allocs).join().unwrap();
    assert_eq!(other, 0, "a fresh thread that only reads starts at zero");
}

#[test]
fn a_bypassing_thread_never_takes_pool_blocks() {
    let a = std::sync::Arc::new(RtAlloc::new());
    a.reserve(&PoolConfig::uniform(8)).unwrap();
    let a2 = a.clone();
    // On a thread of its own: the flag is per thread.
    let (owned, sys) = std::thread::spawn(move || {
        crate::bypass_pool();
        let before = crate::thread_system_allocs();
        let p = unsafe { a2.alloc(l(32, 8)) };
        let owned = a2.owns(p);
        unsafe { a2.dealloc(p, l(32, 8)) };
        (owned, crate::thread_system_allocs() - before)
    })
    .join()
    .unwrap();
    assert!(!owned);
    assert_eq!(sys, 1);
    let s = a.stats();
    assert_eq!((s.bypassed, s.pool_hits, s.fallbacks()), (1, 0, 0));
    // This thread still uses the pool.
    let before = crate::thread_system_allocs();
    let p = unsafe { a.alloc(l(32, 8)) };
    assert!(a.owns(p));
    unsafe { a.dealloc(p, l(32, 8)) };
    assert_eq!(crate::thread_system_allocs(), before);
}
