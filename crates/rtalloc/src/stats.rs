//! Allocation counters: global atomics (Relaxed: they are statistics, not
//! synchronisation) and a per-thread allocation count.

use core::cell::Cell;
use core::sync::atomic::{AtomicU64, Ordering};

thread_local! {
    // `const` init of a `Cell<u64>` (no destructor) compiles to a plain
    // `#[thread_local]` slot: touching it never allocates and never registers
    // a TLS destructor, so the allocator can use it without recursing.
    static THREAD_ALLOCS: Cell<u64> = const { Cell::new(0) };
    static THREAD_SYSTEM: Cell<u64> = const { Cell::new(0) };
    static BYPASS: Cell<bool> = const { Cell::new(false) };
    static THREAD_IPC: Cell<u64> = const { Cell::new(0) };
    static IPC_DEPTH: Cell<u32> = const { Cell::new(0) };
}

/// Restores the nesting depth of [`booked_as_ipc`] even if `f` unwinds.
struct IpcScope(u32);

impl Drop for IpcScope {
    fn drop(&mut self) {
        let _ = IPC_DEPTH.try_with(|d| d.set(self.0));
    }
}

/// Runs `f`, a publish into shared memory, and books the allocation events
/// it makes on this thread as the IPC library's (iceoryx2 0.10 allocates
/// once per loan), apart from the caller's own: [`thread_ipc_allocs`]
/// counts them. Any port can book its publishes so, however deep in a
/// step it sits; nested calls count once.
#[inline]
pub fn booked_as_ipc<T>(f: impl FnOnce() -> T) -> T {
    let depth = IPC_DEPTH.try_with(Cell::get).unwrap_or(0);
    let _ = IPC_DEPTH.try_with(|d| d.set(depth.saturating_add(1)));
    let scope = IpcScope(depth);
    let before = thread_allocs();
    let r = f();
    drop(scope);
    if depth == 0 {
        let n = thread_allocs().wrapping_sub(before);
        let _ = THREAD_IPC.try_with(|c| c.set(c.get().wrapping_add(n)));
    }
    r
}

/// Allocation events of the calling thread booked by [`booked_as_ipc`]
/// (a part of [`thread_allocs`]).
#[inline]
pub fn thread_ipc_allocs() -> u64 {
    THREAD_IPC.try_with(Cell::get).unwrap_or(0)
}

/// Counts one allocation of this thread that went to `System`.
#[inline]
pub(crate) fn bump_thread_system() {
    let _ = THREAD_SYSTEM.try_with(|c| c.set(c.get().wrapping_add(1)));
}

/// Allocation events of the calling thread that reached the system
/// allocator (pool misses, large requests, or a bypassing thread's).
/// Equal values before and after a window prove the thread never entered
/// the system allocator in it.
#[inline]
pub fn thread_system_allocs() -> u64 {
    THREAD_SYSTEM.try_with(Cell::get).unwrap_or(0)
}

/// From now on the calling thread's allocations go straight to `System`
/// and never take pool blocks. For the non-real-time threads of a real-time
/// process (e.g. a writer doing file IO), so their allocations can neither
/// drain the pool the loop relies on nor count as the loop's fallbacks.
pub fn bypass_pool() {
    let _ = BYPASS.try_with(|b| b.set(true));
}

#[inline]
pub(crate) fn bypassing() -> bool {
    BYPASS.try_with(Cell::get).unwrap_or(false)
}

/// Counts one allocation event (alloc, alloc_zeroed or realloc) on this thread.
#[inline]
pub(crate) fn bump_thread() {
    // `try_with` cannot fail for a const, drop-free slot; ignore it anyway so
    // the allocator has no panic path.
    let _ = THREAD_ALLOCS.try_with(|c| c.set(c.get().wrapping_add(1)));
}

/// Allocation events (alloc, alloc_zeroed, realloc) made by the calling
/// thread through any `RtAlloc` since the thread started. Read it before and
/// after a real-time cycle: equal values prove the cycle did not allocate.
#[inline]
pub fn thread_allocs() -> u64 {
    THREAD_ALLOCS.try_with(Cell::get).unwrap_or(0)
}

/// A snapshot of the allocator's counters (all cumulative since start).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct AllocStats {
    /// `alloc` + `alloc_zeroed` calls.
    pub allocs: u64,
    /// `dealloc` calls.
    pub deallocs: u64,
    /// `realloc` calls (each is also one allocation event for `thread_allocs`).
    pub reallocs: u64,
    /// Bytes requested by `alloc`/`alloc_zeroed` and by growing `realloc`s.
    pub bytes_allocated: u64,
    /// Allocations (incl. moving reallocs) served from the pool.
    pub pool_hits: u64,
    /// Blocks returned to the pool.
    pub pool_frees: u64,
    /// Poolable requests sent to `System` because their class was empty.
    pub fallback_exhausted: u64,
    /// Requests sent to `System` because they are too large, over-aligned, or
    /// arrived before `reserve`.
    pub fallback_unpooled: u64,
    /// Reallocs that kept their pool block (new size still fits the class).
    pub realloc_in_place: u64,
    /// Requests of threads that called [`bypass_pool`], sent to `System`
    /// by design (not counted in [`AllocStats::fallbacks`]).
    pub bypassed: u64,
}

impl AllocStats {
    /// Every allocation of a pool-using thread that reached `System` (the
    /// real-time hazard); bypassing threads' requests are not included.
    pub fn fallbacks(&self) -> u64 {
        self.fallback_exhausted + self.fallback_unpooled
    }

    /// Pool blocks currently handed out.
    pub fn pool_in_use(&self) -> u64 {
        self.pool_hits.saturating_sub(self.pool_frees)
    }

    /// Counter-wise difference `self - earlier` (for before/after windows).
    pub fn since(&self, earlier: &AllocStats) -> AllocStats {
        AllocStats {
            allocs: self.allocs.wrapping_sub(earlier.allocs),
            deallocs: self.deallocs.wrapping_sub(earlier.deallocs),
            reallocs: self.reallocs.wrapping_sub(earlier.reallocs),
            bytes_allocated: self.bytes_allocated.wrapping_sub(earlier.bytes_allocated),
            pool_hits: self.pool_hits.wrapping_sub(earlier.pool_hits),
            pool_frees: self.pool_frees.wrapping_sub(earlier.pool_frees),
            fallback_exhausted: self
                .fallback_exhausted
                .wrapping_sub(earlier.fallback_exhausted),
            fallback_unpooled: self
                .fallback_unpooled
                .wrapping_sub(earlier.fallback_unpooled),
            realloc_in_place: self.realloc_in_place.wrapping_sub(earlier.realloc_in_place),
            bypassed: self.bypassed.wrapping_sub(earlier.bypassed),
        }
    }
}

/// The live atomic counters behind [`AllocStats`].
#[derive(Debug)]
pub(crate) struct Counters {
    pub(crate) allocs: AtomicU64,
    pub(crate) deallocs: AtomicU64,
    pub(crate) reallocs: AtomicU64,
    pub(crate) bytes_allocated: AtomicU64,
    pub(crate) pool_hits: AtomicU64,
    pub(crate) pool_frees: AtomicU64,
    pub(crate) fallback_exhausted: AtomicU64,
    pub(crate) fallback_unpooled: AtomicU64,
    pub(crate) realloc_in_place: AtomicU64,
    pub(crate) bypassed: AtomicU64,
}

#[inline]
pub(crate) fn inc(c: &AtomicU64, by: u64) {
    c.fetch_add(by, Ordering::Relaxed);
}

impl Counters {
    pub(crate) const fn new() -> Self {
        Self {
            allocs: AtomicU64::new(0),
            deallocs: AtomicU64::new(0),
            reallocs: AtomicU64::new(0),
            bytes_allocated: AtomicU64::new(0),
            pool_hits: AtomicU64::new(0),
            pool_frees: AtomicU64::new(0),
            fallback_exhausted: AtomicU64::new(0),
            fallback_unpooled: AtomicU64::new(0),
            realloc_in_place: AtomicU64::new(0),
            bypassed: AtomicU64::new(0),
        }
    }

    pub(crate) fn snapshot(&self) -> AllocStats {
        let r = |c: &AtomicU64| c.load(Ordering::Relaxed);
        AllocStats {
            allocs: r(&self.allocs),
            deallocs: r(&self.deallocs),
            reallocs: r(&self.reallocs),
            bytes_allocated: r(&self.bytes_allocated),
            pool_hits: r(&self.pool_hits),
            pool_frees: r(&self.pool_frees),
            fallback_exhausted: r(&self.fallback_exhausted),
            fallback_unpooled: r(&self.fallback_unpooled),
            realloc_in_place: r(&self.realloc_in_place),
            bypassed: r(&self.bypassed),
        }
    }
}
