//! Allocation and page-fault accounting of a loop's steady state: from the
//! first cycle after warm-up to the end of the loop, on the loop thread.

/// Steady-state counts of the loop thread.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SteadyCounts {
    pub cycles: u64,
    /// Allocation events by our code (iceoryx2's loans excluded).
    pub allocs: u64,
    /// Allocation events inside publishes (iceoryx2: one per loan).
    pub ipc_allocs: u64,
    /// Allocations that reached the system allocator (None: rtalloc is not
    /// the global allocator).
    pub system_allocs: Option<u64>,
    pub minor_faults: Option<u64>,
}

#[derive(Debug)]
pub struct Steady {
    warmup: u64,
    started: bool,
    cycles: u64,
    allocs0: u64,
    system0: u64,
    faults0: Option<u64>,
    ipc_allocs0: u64,
    counts_system: bool,
}

fn thread_minor_faults() -> Option<u64> {
    rt::proc_stats::thread_faults().map(|f| f.minor)
}

impl Steady {
    /// `counts_system`: the process's global allocator is `rtalloc` (its
    /// per-thread system-allocation counter is meaningful).
    pub fn new(warmup_cycles: u64, counts_system: bool) -> Self {
        Self {
            warmup: warmup_cycles,
            started: false,
            cycles: 0,
            allocs0: 0,
            system0: 0,
            faults0: None,
            ipc_allocs0: 0,
            counts_system,
        }
    }

    /// Call at the top of every cycle, `cycle` counting from 0.
    #[inline]
    pub fn on_cycle(&mut self, cycle: u64) {
        if self.started {
            self.cycles += 1;
        } else if cycle >= self.warmup {
            // One getrusage, once: the window opens.
            self.started = true;
            self.cycles = 1;
            self.faults0 = thread_minor_faults();
            self.system0 = rtalloc::thread_system_allocs();
            self.ipc_allocs0 = rtalloc::thread_ipc_allocs();
            self.allocs0 = rtalloc::thread_allocs();
        }
    }

    pub fn finish(&self) -> SteadyCounts {
        if !self.started {
            return SteadyCounts::default();
        }
        let total = rtalloc::thread_allocs().wrapping_sub(self.allocs0);
        // The ports book their publishes (`rtalloc::booked_as_ipc`).
        let ipc = rtalloc::thread_ipc_allocs().wrapping_sub(self.ipc_allocs0);
        SteadyCounts {
            cycles: self.cycles,
            allocs: total.saturating_sub(ipc),
            ipc_allocs: ipc,
            system_allocs: self
                .counts_system
                .then(|| rtalloc::thread_system_allocs().wrapping_sub(self.system0)),
            minor_faults: thread_minor_faults()
                .zip(self.faults0)
                .map(|(b, a)| b.saturating_sub(a)),
        }
    }
}
