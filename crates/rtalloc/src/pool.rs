//! `RtAlloc`: a `GlobalAlloc` that serves small requests from a pre-faulted,
//! lock-free pool and forwards everything else to `System`.
//!
//! # Reentrancy
//! Everything reachable from `alloc`/`dealloc`/`realloc` must not allocate:
//! no formatting, no panics (no `unwrap`, no indexing that can fail), no
//! lazily initialised TLS with destructors. `reserve` allocates its arena from
//! `System` directly, never through `self`.

use core::alloc::{GlobalAlloc, Layout};
use core::ptr;
use core::sync::atomic::{AtomicPtr, AtomicU8, AtomicU32, AtomicUsize, Ordering};
use std::alloc::System;

use crate::freelist::FreeList;
use crate::stats::{AllocStats, Counters, bump_thread, bump_thread_system, bypassing, inc};

/// Number of size classes: 16, 32, 64, 128, 256, 512, 1024 bytes.
pub const CLASS_COUNT: usize = 7;
/// Smallest block; every pooled request is rounded up to a power of two ≥ this.
pub const MIN_BLOCK: usize = 16;
/// Largest pooled request (size or alignment); larger ones go to `System`.
pub const MAX_BLOCK: usize = MIN_BLOCK << (CLASS_COUNT - 1);
/// Block indices are stored as `u32` with 0 meaning "none".
pub const MAX_BLOCKS_PER_CLASS: u32 = u32::MAX - 1;

const PAGE: usize = 4096;
const UNRESERVED: u8 = 0;
const RESERVING: u8 = 1;
const READY: u8 = 2;

/// Block size of class `i`.
pub const fn class_size(i: usize) -> usize {
    MIN_BLOCK << i
}

/// The class serving `size`/`align`, or `None` if it must go to `System`.
///
/// Blocks are power-of-two sized and aligned to their size (each class
/// region starts on a page), so any alignment ≤ the block size is met.
#[inline]
pub const fn class_for(size: usize, align: usize) -> Option<usize> {
    let need = if size > align { size } else { align };
    if need > MAX_BLOCK {
        return None;
    }
    let need = if need < MIN_BLOCK { MIN_BLOCK } else { need };
    Some((need.next_power_of_two().trailing_zeros() - MIN_BLOCK.trailing_zeros()) as usize)
}

/// How many blocks each class gets.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PoolConfig {
    pub blocks: [u32; CLASS_COUNT],
}

impl PoolConfig {
    /// `n` blocks in every class.
    pub const fn uniform(n: u32) -> Self {
        Self {
            blocks: [n; CLASS_COUNT],
        }
    }

    /// About `bytes` of blocks in every class (fewer, larger blocks for the
    /// big classes).
    pub fn bytes_per_class(bytes: usize) -> Self {
        let mut blocks = [0; CLASS_COUNT];
        for (i, b) in blocks.iter_mut().enumerate() {
            *b = u32::try_from(bytes / class_size(i)).unwrap_or(MAX_BLOCKS_PER_CLASS);
        }
        Self { blocks }
    }
}

impl Default for PoolConfig {
    /// 1024 blocks per class: ≈ 2 MiB of arena, far more than a loop needs.
    fn default() -> Self {
        Self::uniform(1024)
    }
}

/// What `reserve` set aside.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ReserveReport {
    /// Bytes of arena (blocks, page padding and free-list links), all pre-faulted.
    pub arena_bytes: usize,
    pub blocks: [u32; CLASS_COUNT],
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum ReserveError {
    #[error("the pool was already reserved (reserve once, at process start)")]
    AlreadyReserved,
    #[error("class {class} asks for {blocks} blocks, more than {MAX_BLOCKS_PER_CLASS}")]
    TooManyBlocks { class: usize, blocks: u32 },
    #[error("the arena size overflows usize")]
    SizeOverflow,
    #[error("the system could not provide {bytes} bytes for the arena")]
    OutOfMemory { bytes: usize },
}

/// One size class: its block region, its links, its free list.
#[derive(Debug)]
struct Class {
    free: FreeList,
    base: AtomicUsize,
    end: AtomicUsize,
    links: AtomicPtr<AtomicU32>,
    blocks: AtomicUsize,
}

impl Class {
    const fn new() -> Self {
        Self {
            free: FreeList::new(),
            base: AtomicUsize::new(0),
            end: AtomicUsize::new(0),
            links: AtomicPtr::new(ptr::null_mut()),
            blocks: AtomicUsize::new(0),
        }
    }

    #[inline]
    fn links(&self) -> &[AtomicU32] {
        let p = self.links.load(Ordering::Relaxed);
        if p.is_null() {
            return &[];
        }
        // SAFETY: set once by `reserve` to `blocks` initialised atomics inside
        // the arena, which is never freed.
        unsafe { core::slice::from_raw_parts(p, self.blocks.load(Ordering::Relaxed)) }
    }
}

/// The allocator. Install it with
/// `#[global_allocator] static A: RtAlloc = RtAlloc::new();` and call
/// [`RtAlloc::reserve`] once at process start, before `mlockall`.
#[derive(Debug)]
pub struct RtAlloc {
    state: AtomicU8,
    arena_start: AtomicUsize,
    arena_end: AtomicUsize,
    classes: [Class; CLASS_COUNT],
    counters: Counters,
}

impl Default for RtAlloc {
    fn default() -> Self {
        Self::new()
    }
}

/// Why a request went to `System`.
enum Miss {
    Exhausted,
    Unpooled,
    Bypass,
}

impl RtAlloc {
    pub const fn new() -> Self {
        Self {
            state: AtomicU8::new(UNRESERVED),
            arena_start: AtomicUsize::new(0),
            arena_end: AtomicUsize::new(0),
            classes: [const { Class::new() }; CLASS_COUNT],
            counters: Counters::new(),
        }
    }

    /// Allocates and pre-faults the arena (one `System` allocation, every
    /// page written) and links every block into its class's free list.
    ///
    /// Call once, early, from one thread, before locking memory and before
    /// any real-time loop starts. The arena lives until the process exits.
    pub fn reserve(&self, config: &PoolConfig) -> Result<ReserveReport, ReserveError> {
        if self
            .state
            .compare_exchange(UNRESERVED, RESERVING, Ordering::AcqRel, Ordering::Acquire)
            .is_err()
        {
            return Err(ReserveError::AlreadyReserved);
        }
        let result = self.reserve_inner(config);
        let next = if result.is_ok() { READY } else { UNRESERVED };
        self.state.store(next, Ordering::Release);
        result
    }

    fn reserve_inner(&self, config: &PoolConfig) -> Result<ReserveReport, ReserveError> {
        let round = |v: usize| {
            v.checked_next_multiple_of(PAGE)
                .ok_or(ReserveError::SizeOverflow)
        };
        let mut region_off = [0usize; CLASS_COUNT];
        let mut off = 0usize;
        let mut total_blocks = 0usize;
        for (class, &blocks) in config.blocks.iter().enumerate() {
            if blocks > MAX_BLOCKS_PER_CLASS {
                return Err(ReserveError::TooManyBlocks { class, blocks });
            }
            let region = (blocks as usize)
                .checked_mul(class_size(class))
                .ok_or(ReserveError::SizeOverflow)?;
            region_off[class] = off;
            off = round(off.checked_add(region).ok_or(ReserveError::SizeOverflow)?)?;
            total_blocks += blocks as usize;
        }
        let links_off = off;
        let links_bytes = total_blocks
            .checked_mul(size_of::<AtomicU32>())
            .ok_or(ReserveError::SizeOverflow)?;
        let bytes = round(
            links_off
                .checked_add(links_bytes)
                .ok_or(ReserveError::SizeOverflow)?,
        )?;
        let report = ReserveReport {
            arena_bytes: bytes,
            blocks: config.blocks,
        };
        if bytes == 0 {
            return Ok(report);
        }
        let layout =
            Layout::from_size_align(bytes, PAGE).map_err(|_| ReserveError::SizeOverflow)?;
        // SAFETY: non-zero size. From `System`, not `self`: no recursion.
        let arena = unsafe { System.alloc(layout) };
        if arena.is_null() {
            return Err(ReserveError::OutOfMemory { bytes });
        }
        // Pre-fault: writing every page now makes the kernel back it, so the
        // real-time loop never takes a page fault on a pool block. Zero is
        // also a valid `AtomicU32` for the links.
        // SAFETY: `arena` is valid for `bytes` writes.
        unsafe { ptr::write_bytes(arena, 0, bytes) };

        let base = arena as usize;
        let mut link_index = 0usize;
        for (i, class) in self.classes.iter().enumerate() {
            let blocks = config.blocks[i] as usize;
            // SAFETY: inside the arena (sizes computed above); 4-aligned
            // because `links_off` is page-aligned.
            let links = unsafe {
                arena
                    .add(links_off + link_index * size_of::<AtomicU32>())
                    .cast::<AtomicU32>()
            };
            link_index += blocks;
            // SAFETY: `blocks` zeroed atomics at `links`, nobody else sees them yet.
            class
                .free
                .init(unsafe { core::slice::from_raw_parts(links, blocks) });
            let start = base + region_off[i];
            class.base.store(start, Ordering::Relaxed);
            class
                .end
                .store(start + blocks * class_size(i), Ordering::Relaxed);
            class.links.store(links, Ordering::Relaxed);
            class.blocks.store(blocks, Ordering::Relaxed);
        }
        self.arena_start.store(base, Ordering::Relaxed);
        self.arena_end.store(base + links_off, Ordering::Relaxed);
        Ok(report)
    }

    pub fn is_reserved(&self) -> bool {
        self.state.load(Ordering::Acquire) == READY
    }

    /// Counters since start (Relaxed loads: a consistent-enough snapshot).
    pub fn stats(&self) -> AllocStats {
        self.counters.snapshot()
    }

    /// See [`crate::thread_allocs`].
    pub fn thread_allocs() -> u64 {
        crate::stats::thread_allocs()
    }

    /// Blocks reserved per class (zeros before `reserve`).
    pub fn capacity(&self) -> [usize; CLASS_COUNT] {
        let mut out = [0; CLASS_COUNT];
        for (o, c) in out.iter_mut().zip(&self.classes) {
            *o = c.blocks.load(Ordering::Relaxed);
        }
        out
    }

    /// True if `p` points into a pool block (i.e. was served by the pool).
    pub fn owns(&self, p: *const u8) -> bool {
        self.locate(p).is_some()
    }

    /// (class, block index) of a pool pointer. O(1): one range check, then
    /// at most `CLASS_COUNT` comparisons.
    #[inline]
    fn locate(&self, p: *const u8) -> Option<(usize, usize)> {
        let a = p as usize;
        if a < self.arena_start.load(Ordering::Relaxed)
            || a >= self.arena_end.load(Ordering::Relaxed)
        {
            return None;
        }
        for (i, c) in self.classes.iter().enumerate() {
            let base = c.base.load(Ordering::Relaxed);
            if a >= base && a < c.end.load(Ordering::Relaxed) {
                return Some((i, (a - base) >> (i + MIN_BLOCK.trailing_zeros() as usize)));
            }
        }
        None
    }

    /// A pool block for `layout`, or why not.
    #[inline]
    fn try_pool(&self, layout: Layout) -> Result<*mut u8, Miss> {
        if bypassing() {
            return Err(Miss::Bypass);
        }
        let Some(i) = class_for(layout.size(), layout.align()) else {
            return Err(Miss::Unpooled);
        };
        if self.state.load(Ordering::Acquire) != READY {
            return Err(Miss::Unpooled);
        }
        let Some(class) = self.classes.get(i) else {
            return Err(Miss::Unpooled);
        };
        match class.free.pop(class.links()) {
            Some(idx) => {
                inc(&self.counters.pool_hits, 1);
                Ok((class.base.load(Ordering::Relaxed) + idx * class_size(i)) as *mut u8)
            }
            None => Err(Miss::Exhausted),
        }
    }

    #[inline]
    fn count_miss(&self, m: Miss) {
        bump_thread_system();
        match m {
            Miss::Exhausted => inc(&self.counters.fallback_exhausted, 1),
            Miss::Unpooled => inc(&self.counters.fallback_unpooled, 1),
            Miss::Bypass => inc(&self.counters.bypassed, 1),
        }
    }

    #[inline]
    fn release(&self, class: usize, idx: usize) {
        if let Some(c) = self.classes.get(class) {
            c.free.push(c.links(), idx);
            inc(&self.counters.pool_frees, 1);
        }
    }

    #[inline]
    fn count_alloc(&self, bytes: usize) {
        inc(&self.counters.allocs, 1);
        inc(&self.counters.bytes_allocated, bytes as u64);
        bump_thread();
    }
}

// SAFETY: pool blocks are disjoint, at least `layout.size()` long and aligned
// to their power-of-two size ≥ `layout.align()` (see `class_for`); a block
// is handed out by exactly one successful pop until it is pushed back.
// Everything else is `System`'s, freed by `System`.
unsafe impl GlobalAlloc for RtAlloc {
    #[inline]
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        self.count_alloc(layout.size());
        match self.try_pool(layout) {
            Ok(p) => p,
            Err(m) => {
                self.count_miss(m);
                // SAFETY: caller's layout contract is passed through.
                unsafe { System.alloc(layout) }
            }
        }
    }

    #[inline]
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        self.count_alloc(layout.size());
        match self.try_pool(layout) {
            Ok(p) => {
                // SAFETY: `p` is a fresh block of at least `layout.size()` bytes.
                unsafe { ptr::write_bytes(p, 0, layout.size()) };
                p
            }
            Err(m) => {
                self.count_miss(m);
                // SAFETY: caller's layout contract is passed through.
                unsafe { System.alloc_zeroed(layout) }
            }
        }
    }

    #[inline]
    unsafe fn dealloc(&self, p: *mut u8, layout: Layout) {
        inc(&self.counters.deallocs, 1);
        match self.locate(p) {
            Some((class, idx)) => self.release(class, idx),
            // SAFETY: not a pool block, so `System` allocated it with `layout`.
            None => unsafe { System.dealloc(p, layout) },
        }
    }

    unsafe fn realloc(&self, p: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        inc(&self.counters.reallocs, 1);
        inc(
            &self.counters.bytes_allocated,
            new_size.saturating_sub(layout.size()) as u64,
        );
        bump_thread();
        // SAFETY: the GlobalAlloc contract guarantees `new_size`, rounded to
        // `layout.align()`, does not overflow isize.
        let new_layout = unsafe { Layout::from_size_align_unchecked(new_size, layout.align()) };
        let copy = layout.size().min(new_size);
        match self.locate(p) {
            Some((class, idx)) => {
                if new_size <= class_size(class) {
                    inc(&self.counters.realloc_in_place, 1);
                    return p;
                }
                let q = match self.try_pool(new_layout) {
                    Ok(q) => q,
                    Err(m) => {
                        self.count_miss(m);
                        // SAFETY: valid non-zero layout (caller contract).
                        unsafe { System.alloc(new_layout) }
                    }
                };
                if !q.is_null() {
                    // SAFETY: distinct blocks, both at least `copy` bytes.
                    unsafe { ptr::copy_nonoverlapping(p, q, copy) };
                    self.release(class, idx);
                }
                q
            }
            None => match self.try_pool(new_layout) {
                Ok(q) => {
                    // SAFETY: `q` is a fresh pool block, `p` a System block;
                    // both hold at least `copy` bytes; `p` was allocated by
                    // System with `layout`.
                    unsafe {
                        ptr::copy_nonoverlapping(p, q, copy);
                        System.dealloc(p, layout);
                    }
                    q
                }
                Err(m) => {
                    self.count_miss(m);
                    // SAFETY: `p` is System's, allocated with `layout`.
                    unsafe { System.realloc(p, layout, new_size) }
                }
            },
        }
    }
}

#[cfg(test)]
mod tests;
