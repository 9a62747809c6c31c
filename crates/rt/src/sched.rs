//! Applying real-time settings to the calling thread, step by step, never aborting.
//!
//! Why never abort: the same binary runs on a tuned PREEMPT_RT box as root and on a laptop or CI
//! container as a user. Each step that cannot be applied is recorded in
//! [`RtApplied::not_applied`] with the exact reason and the loop still runs; the caller decides
//! whether to warn (once) or refuse. The record is read back from the kernel, not assumed.
//!
//! Order: memory first (mlockall, stack prefault), then affinity, then SCHED_FIFO last, so the
//! page-faulting of `mlockall(MCL_CURRENT)` does not run at real-time priority and starve the
//! other processes on a small machine.

use thread_priority::{
    RealtimeThreadSchedulePolicy, ThreadPriority, ThreadPriorityValue, ThreadSchedulePolicy,
    set_thread_priority_and_policy, thread_native_id,
};

/// What the caller asks for.
#[derive(Debug, Clone, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct RtRequest {
    /// Pin the current thread to this CPU.
    pub core: Option<usize>,
    /// SCHED_FIFO priority (1..=99) for the current thread.
    pub priority: Option<u8>,
    /// `mlockall(MCL_CURRENT | MCL_FUTURE)` for the whole process.
    pub mlockall: bool,
    /// Touch this many KiB of the current thread's stack so later calls do not page-fault.
    pub prefault_stack_kib: usize,
}

/// What the kernel actually gave.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct RtApplied {
    /// Scheduling policy read back after applying: "SCHED_FIFO", "SCHED_OTHER", or another name.
    pub policy: String,
    /// Real-time priority read back (None unless a real-time policy is in force).
    pub priority: Option<u8>,
    /// The single CPU the thread is pinned to, read back (None if not pinned to one CPU).
    pub core: Option<usize>,
    /// Whether mlockall succeeded in this call.
    pub mlockall: bool,
    /// KiB of stack actually touched.
    pub stack_prefaulted_kib: usize,
    /// One line per requested step that failed, saying what and why.
    pub not_applied: Vec<String>,
}

/// Bytes kept free below the prefaulted region so the prefault can never hit the guard page.
const STACK_MARGIN_KIB: usize = 64;
/// The prefault touches the stack in frames of this size.
const PREFAULT_FRAME_KIB: usize = 16;

/// Apply `req` to the calling thread (and, for mlockall, the process).
pub fn apply(req: &RtRequest) -> RtApplied {
    let mut not_applied = Vec::new();

    let mlockall = req.mlockall && apply_mlockall(&mut not_applied);
    let stack_prefaulted_kib = if req.prefault_stack_kib > 0 {
        apply_prefault(req.prefault_stack_kib, &mut not_applied)
    } else {
        0
    };
    if let Some(core) = req.core {
        apply_core(core, &mut not_applied);
    }
    if let Some(priority) = req.priority {
        apply_fifo(priority, &mut not_applied);
    }

    let (policy, priority) = current_policy();
    RtApplied {
        policy,
        priority,
        core: pinned_core(),
        mlockall,
        stack_prefaulted_kib,
        not_applied,
    }
}

fn errno() -> i32 {
    std::io::Error::last_os_error().raw_os_error().unwrap_or(0)
}

fn errno_name(e: i32) -> String {
    match e {
        libc::EPERM => "EPERM".into(),
        libc::EINVAL => "EINVAL".into(),
        libc::ENOMEM => "ENOMEM".into(),
        libc::EAGAIN => "EAGAIN".into(),
        libc::ESRCH => "ESRCH".into(),
        other => format!("errno {other}"),
    }
}

/// (soft, hard) limit; `None` = unlimited.
fn rlimit(resource: libc::__rlimit_resource_t) -> Option<(Option<u64>, Option<u64>)> {
    let mut lim = libc::rlimit {
        rlim_cur: 0,
        rlim_max: 0,
    };
    // SAFETY: `lim` is a valid, writable rlimit.
    if unsafe { libc::getrlimit(resource, &mut lim) } != 0 {
        return None;
    }
    let conv = |v: libc::rlim_t| (v != libc::RLIM_INFINITY).then_some(v);
    Some((conv(lim.rlim_cur), conv(lim.rlim_max)))
}

pub(crate) fn rlimit_rtprio() -> Option<(Option<u64>, Option<u64>)> {
    rlimit(libc::RLIMIT_RTPRIO)
}

pub(crate) fn rlimit_memlock() -> Option<(Option<u64>, Option<u64>)> {
    rlimit(libc::RLIMIT_MEMLOCK)
}

pub(crate) fn fmt_limit(v: Option<u64>) -> String {
    v.map_or_else(|| "unlimited".into(), |v| v.to_string())
}

fn apply_mlockall(not_applied: &mut Vec<String>) -> bool {
    // SAFETY: mlockall takes flags only.
    if unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) } == 0 {
        return true;
    }
    let e = errno();
    let why = match e {
        libc::ENOMEM | libc::EAGAIN => {
            let lim = rlimit_memlock()
                .map(|(soft, _)| match soft {
                    Some(b) => format!("RLIMIT_MEMLOCK = {} KiB", b / 1024),
                    None => "RLIMIT_MEMLOCK = unlimited".into(),
                })
                .unwrap_or_else(|| "RLIMIT_MEMLOCK unknown".into());
            format!("{lim} too small; ulimit -l unlimited or run as root")
        }
        libc::EPERM => "need root or CAP_IPC_LOCK".into(),
        _ => "unexpected error".into(),
    };
    not_applied.push(format!("mlockall: {} ({why})", errno_name(e)));
    false
}

/// Bounds of the current thread's stack: (lowest address, size in bytes).
fn stack_bounds() -> Option<(usize, usize)> {
    // SAFETY: zeroed pthread_attr_t is a valid out-parameter for pthread_getattr_np, which
    // initialises it; we destroy it after reading.
    unsafe {
        let mut attr: libc::pthread_attr_t = std::mem::zeroed();
        if libc::pthread_getattr_np(libc::pthread_self(), &mut attr) != 0 {
            return None;
        }
        let mut addr: *mut libc::c_void = std::ptr::null_mut();
        let mut size: libc::size_t = 0;
        let rc = libc::pthread_attr_getstack(&attr, &mut addr, &mut size);
        libc::pthread_attr_destroy(&mut attr);
        (rc == 0).then_some((addr as usize, size))
    }
}

fn apply_prefault(requested_kib: usize, not_applied: &mut Vec<String>) -> usize {
    let marker = 0u8;
    let sp = std::hint::black_box(&marker) as *const u8 as usize;
    let available_kib = stack_bounds()
        .filter(|&(low, size)| sp > low && sp <= low + size)
        .map(|(low, _)| ((sp - low) / 1024).saturating_sub(STACK_MARGIN_KIB));
    let target_kib = match available_kib {
        Some(avail) if avail < requested_kib => {
            not_applied.push(format!(
                "stack prefault {requested_kib} KiB: only {avail} KiB of stack left below the \
                 caller (keeping {STACK_MARGIN_KIB} KiB margin); prefaulted {avail} KiB, \
                 spawn the thread with a larger stack"
            ));
            avail
        }
        Some(_) => requested_kib,
        None => {
            not_applied.push(format!(
                "stack prefault {requested_kib} KiB: could not read the thread's stack bounds \
                 (pthread_getattr_np); nothing prefaulted"
            ));
            0
        }
    };
    let frames = target_kib / PREFAULT_FRAME_KIB;
    touch_stack(frames);
    frames * PREFAULT_FRAME_KIB
}

/// Touch `frames` stack frames of PREFAULT_FRAME_KIB each, one write per page, by recursion (a
/// runtime-sized array cannot live on the stack). `black_box` keeps the writes and the
/// recursion from being optimised away.
#[inline(never)]
fn touch_stack(frames: usize) {
    if frames == 0 {
        return;
    }
    let mut buf = [0u8; PREFAULT_FRAME_KIB * 1024];
    for page in buf.chunks_mut(4096) {
        page[0] = 1;
    }
    std::hint::black_box(&mut buf);
    touch_stack(std::hint::black_box(frames - 1));
    std::hint::black_box(&buf);
}

fn apply_core(core: usize, not_applied: &mut Vec<String>) {
    let setsize = libc::CPU_SETSIZE as usize;
    if core >= setsize {
        not_applied.push(format!(
            "pin to core {core}: beyond CPU_SETSIZE ({setsize})"
        ));
        return;
    }
    let allowed = affinity_cpus();
    if !allowed.is_empty() && !allowed.contains(&core) {
        not_applied.push(format!(
            "pin to core {core}: core not in this thread's allowed set {allowed:?} \
             (offline, absent, or excluded by the cpuset/taskset)"
        ));
        return;
    }
    if !core_affinity::set_for_current(core_affinity::CoreId { id: core }) {
        let e = errno();
        not_applied.push(format!(
            "pin to core {core}: sched_setaffinity failed: {}",
            errno_name(e)
        ));
        return;
    }
    if pinned_core() != Some(core) {
        not_applied.push(format!(
            "pin to core {core}: sched_setaffinity returned success but the read-back mask is \
             {:?}",
            affinity_cpus()
        ));
    }
}

/// CPUs in the calling thread's affinity mask (empty if it cannot be read).
pub(crate) fn affinity_cpus() -> Vec<usize> {
    // SAFETY: zeroed cpu_set_t is a valid empty set; sched_getaffinity(0) fills it for the
    // calling thread.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        if libc::sched_getaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &mut set) != 0 {
            return Vec::new();
        }
        (0..libc::CPU_SETSIZE as usize)
            .filter(|&i| libc::CPU_ISSET(i, &set))
            .collect()
    }
}

fn pinned_core() -> Option<usize> {
    match affinity_cpus().as_slice() {
        [only] => Some(*only),
        _ => None,
    }
}

fn apply_fifo(priority: u8, not_applied: &mut Vec<String>) {
    let value = match ThreadPriorityValue::try_from(priority) {
        Ok(v) if priority >= 1 => v,
        _ => {
            not_applied.push(format!(
                "SCHED_FIFO {priority}: priority out of range (SCHED_FIFO takes 1..=99)"
            ));
            return;
        }
    };
    let result = set_thread_priority_and_policy(
        thread_native_id(),
        ThreadPriority::Crossplatform(value),
        ThreadSchedulePolicy::Realtime(RealtimeThreadSchedulePolicy::Fifo),
    );
    let why = match result {
        Ok(()) => return,
        Err(thread_priority::Error::OS(libc::EPERM)) => {
            let lim = rlimit_rtprio()
                .map(|(soft, _)| format!("RLIMIT_RTPRIO is {}", fmt_limit(soft)))
                .unwrap_or_else(|| "RLIMIT_RTPRIO unknown".into());
            format!(
                "EPERM (need root or RLIMIT_RTPRIO ≥ {priority}; {lim}; in a container also \
                 CAP_SYS_NICE and an RT runtime budget)"
            )
        }
        Err(thread_priority::Error::OS(e)) => errno_name(e),
        Err(other) => other.to_string(),
    };
    not_applied.push(format!("SCHED_FIFO {priority}: {why}"));
}

/// Policy name and real-time priority of the calling thread, read from the kernel.
fn current_policy() -> (String, Option<u8>) {
    let mut policy: libc::c_int = 0;
    // SAFETY: zeroed sched_param is valid; both out-pointers are writable.
    let mut param: libc::sched_param = unsafe { std::mem::zeroed() };
    let rc = unsafe { libc::pthread_getschedparam(libc::pthread_self(), &mut policy, &mut param) };
    if rc != 0 {
        return (format!("unknown ({})", errno_name(rc)), None);
    }
    let name = match policy {
        libc::SCHED_FIFO => "SCHED_FIFO",
        libc::SCHED_RR => "SCHED_RR",
        libc::SCHED_OTHER => "SCHED_OTHER",
        libc::SCHED_BATCH => "SCHED_BATCH",
        libc::SCHED_IDLE => "SCHED_IDLE",
        _ => "unknown",
    };
    let rt = matches!(policy, libc::SCHED_FIFO | libc::SCHED_RR);
    let prio = u8::try_from(param.sched_priority).ok().filter(|_| rt);
    (name.to_string(), prio)
}

#[cfg(test)]
mod tests {
    use super::*;

    // Each test runs on its own harness thread, so thread-level settings do not leak between
    // tests. mlockall is process-wide and tested in tests/sched_apply.rs, its own process.

    #[test]
    fn empty_request_is_sched_other_with_nothing_missing() {
        let applied = apply(&RtRequest::default());
        assert_eq!(applied.policy, "SCHED_OTHER");
        assert_eq!(applied.priority, None);
        assert!(!applied.mlockall);
        assert_eq!(applied.stack_prefaulted_kib, 0);
        assert!(applied.not_applied.is_empty(), "{:?}", applied.not_applied);
    }

    #[test]
    fn pinning_sets_the_affinity_mask() {
        let allowed = affinity_cpus();
        let core = *allowed.last().unwrap();
        let applied = apply(&RtRequest {
            core: Some(core),
            ..RtRequest::default()
        });
        assert!(applied.not_applied.is_empty(), "{:?}", applied.not_applied);
        assert_eq!(applied.core, Some(core));
        assert_eq!(affinity_cpus(), vec![core]);
    }

    #[test]
    fn pinning_to_an_absent_core_is_reported() {
        let applied = apply(&RtRequest {
            core: Some(1000),
            ..RtRequest::default()
        });
        assert_eq!(applied.not_applied.len(), 1);
        assert!(applied.not_applied[0].starts_with("pin to core 1000: core not in"));
        let applied = apply(&RtRequest {
            core: Some(usize::MAX),
            ..RtRequest::default()
        });
        assert!(applied.not_applied[0].contains("CPU_SETSIZE"));
    }

    #[test]
    fn fifo_is_applied_or_reported() {
        let applied = apply(&RtRequest {
            priority: Some(10),
            ..RtRequest::default()
        });
        if applied.not_applied.is_empty() {
            assert_eq!(applied.policy, "SCHED_FIFO");
            assert_eq!(applied.priority, Some(10));
        } else {
            assert_eq!(applied.policy, "SCHED_OTHER");
            assert_eq!(applied.not_applied.len(), 1);
            assert!(
                applied.not_applied[0].starts_with("SCHED_FIFO 10: "),
                "{:?}",
                applied.not_applied
            );
        }
    }

    #[test]
    fn fifo_priority_out_of_range_is_reported() {
        for p in [0u8, 100, 255] {
            let applied = apply(&RtRequest {
                priority: Some(p),
                ..RtRequest::default()
            });
            assert_eq!(applied.policy, "SCHED_OTHER");
            assert_eq!(
                applied.not_applied,
                vec![format!(
                    "SCHED_FIFO {p}: priority out of range (SCHED_FIFO takes 1..=99)"
                )]
            );
        }
    }

    #[test]
    fn stack_prefault_touches_what_fits() {
        // A 1 MiB thread; glibc may hand out a larger cached stack, so read the real size.
        let handle = std::thread::Builder::new()
            .stack_size(1024 * 1024)
            .spawn(|| {
                let small = apply(&RtRequest {
                    prefault_stack_kib: 256,
                    ..RtRequest::default()
                });
                let huge = apply(&RtRequest {
                    prefault_stack_kib: 64 * 1024,
                    ..RtRequest::default()
                });
                (small, huge, stack_bounds().map(|(_, size)| size / 1024))
            })
            .unwrap();
        let (small, huge, stack_kib) = handle.join().unwrap();
        let stack_kib = stack_kib.unwrap();
        assert!((1024..64 * 1024).contains(&stack_kib), "{stack_kib}");
        assert_eq!(small.stack_prefaulted_kib, 256);
        assert!(small.not_applied.is_empty(), "{:?}", small.not_applied);
        // Capped below the stack size minus the margin, yet most of the stack was touched.
        assert!(
            huge.stack_prefaulted_kib <= stack_kib - STACK_MARGIN_KIB,
            "{huge:?} of {stack_kib}"
        );
        assert!(
            huge.stack_prefaulted_kib + STACK_MARGIN_KIB + 128 >= stack_kib,
            "{huge:?} of {stack_kib}"
        );
        assert_eq!(huge.not_applied.len(), 1);
        assert!(huge.not_applied[0].starts_with("stack prefault 65536 KiB: only"));
    }

    #[test]
    fn applied_serialises() {
        let applied = apply(&RtRequest::default());
        let json = serde_json::to_value(&applied).unwrap();
        assert_eq!(json["policy"], "SCHED_OTHER");
        assert!(json["not_applied"].as_array().unwrap().is_empty());
    }
}
