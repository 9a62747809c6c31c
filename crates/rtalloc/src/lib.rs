//! Allocation counting and a real-time-safe pool allocator.
//!
//! [`RtAlloc`] forwards to `std::alloc::System` but serves small requests
//! (≤ [`MAX_BLOCK`] bytes and alignment) from a pre-allocated, pre-faulted
//! arena with one lock-free free list per power-of-two size class. After
//! [`RtAlloc::reserve`] (called once at start, before `mlockall`) the
//! remaining per-cycle allocations of a real-time loop (e.g. iceoryx2's one
//! small allocation per `loan_uninit`) cost one CAS each and never enter the
//! system allocator or fault a page.
//!
//! ```no_run
//! #[global_allocator]
//! static ALLOC: rtalloc::RtAlloc = rtalloc::RtAlloc::new();
//!
//! fn main() {
//!     ALLOC.reserve(&rtalloc::PoolConfig::default()).expect("arena");
//!     // mlockall, then the loop; per cycle:
//!     let before = rtalloc::thread_allocs();
//!     // ... cycle ...
//!     let allocated_this_cycle = rtalloc::thread_allocs() - before;
//! }
//! ```
//!
//! Counters are global atomics updated with `Relaxed` ordering (statistics,
//! not synchronisation); [`thread_allocs`] is per thread.

mod freelist;
mod pool;
mod stats;

pub use pool::{
    CLASS_COUNT, MAX_BLOCK, MAX_BLOCKS_PER_CLASS, MIN_BLOCK, PoolConfig, ReserveError,
    ReserveReport, RtAlloc, class_for, class_size,
};
pub use stats::{
    AllocStats, booked_as_ipc, bypass_pool, thread_allocs, thread_ipc_allocs, thread_system_allocs,
};
