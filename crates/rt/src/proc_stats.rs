//! Process memory and page-fault counters, to prove a loop's steady state touches no new pages:
//! read the fault counters before and after a window of cycles and require the difference to be
//! zero. `getrusage` is used for faults (one syscall, no parsing, no allocation); RSS comes from
//! `/proc/self/statm` (allocates, so read it outside the loop).

/// Page-fault counts from `getrusage`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
pub struct FaultCounts {
    /// Faults served without IO (first touch of a page, copy-on-write, ...).
    pub minor: u64,
    /// Faults that needed IO (swap-in, file read).
    pub major: u64,
}

fn rusage(who: libc::c_int) -> Option<FaultCounts> {
    // SAFETY: zeroed rusage is a valid out-parameter.
    let mut ru: libc::rusage = unsafe { std::mem::zeroed() };
    // SAFETY: `ru` is valid and writable; `who` is RUSAGE_SELF or RUSAGE_THREAD.
    if unsafe { libc::getrusage(who, &mut ru) } != 0 {
        return None;
    }
    Some(FaultCounts {
        minor: u64::try_from(ru.ru_minflt).ok()?,
        major: u64::try_from(ru.ru_majflt).ok()?,
    })
}

/// Faults of the whole process.
pub fn process_faults() -> Option<FaultCounts> {
    rusage(libc::RUSAGE_SELF)
}

/// Faults of the calling thread only (what a real-time loop should check about itself).
pub fn thread_faults() -> Option<FaultCounts> {
    rusage(libc::RUSAGE_THREAD)
}

/// Minor page faults of the process.
pub fn minor_faults() -> Option<u64> {
    process_faults().map(|f| f.minor)
}

/// Major page faults of the process.
pub fn major_faults() -> Option<u64> {
    process_faults().map(|f| f.major)
}

/// Resident set size of the process in KiB.
pub fn rss_kib() -> Option<u64> {
    let statm = std::fs::read_to_string("/proc/self/statm").ok()?;
    let resident_pages: u64 = statm.split_whitespace().nth(1)?.parse().ok()?;
    // SAFETY: sysconf takes a name only.
    let page = unsafe { libc::sysconf(libc::_SC_PAGESIZE) };
    let page = u64::try_from(page).ok().filter(|&p| p > 0)?;
    Some(resident_pages * page / 1024)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rss_is_positive() {
        let rss = rss_kib().unwrap();
        assert!(rss > 0);
    }

    #[test]
    fn touching_new_pages_raises_thread_minor_faults() {
        let before = thread_faults().unwrap();
        // 4 MiB freshly mapped and written: at least one first-touch fault per page unless
        // the allocator recycled touched memory, which cannot cover all 1024 pages here.
        let mut v = vec![0u8; 4 << 20];
        for page in v.chunks_mut(4096) {
            page[0] = 1;
        }
        std::hint::black_box(&v);
        let after = thread_faults().unwrap();
        assert!(after.minor > before.minor, "{before:?} -> {after:?}");
        assert!(minor_faults().unwrap() >= after.minor);
        assert!(major_faults().is_some());
    }
}
