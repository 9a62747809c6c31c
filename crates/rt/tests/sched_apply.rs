//! mlockall is process-wide, so it is exercised here, in a test binary of its own.
//!
//! As root (CI) every step must take effect, checked against the kernel
//! directly rather than against `apply`'s own read-back. As a user, a step
//! that needs privilege must be explained with its cause and have no
//! effect, or take effect and not be explained (a raised RLIMIT_RTPRIO or
//! RLIMIT_MEMLOCK, CAP_SYS_NICE); pinning to an allowed core needs no
//! privilege and must always take effect.

#![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test

use rt::{RtApplied, RtRequest, apply};

const CORE: usize = 0;
const PRIORITY: u8 = 5;

/// What the kernel says about the calling thread, asked directly.
#[derive(Debug)]
struct Kernel {
    policy: libc::c_int,
    priority: libc::c_int,
    cpus: Vec<usize>,
}

fn kernel_view() -> Kernel {
    // SAFETY: pid 0 is the calling thread; `param` and `set` are valid, writable out-params
    // (zeroed sched_param and cpu_set_t are valid values).
    unsafe {
        let policy = libc::sched_getscheduler(0);
        assert!(policy >= 0, "sched_getscheduler failed");
        let mut param: libc::sched_param = std::mem::zeroed();
        assert_eq!(libc::sched_getparam(0, &mut param), 0, "sched_getparam");
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        let size = std::mem::size_of::<libc::cpu_set_t>();
        assert_eq!(libc::sched_getaffinity(0, size, &mut set), 0);
        let cpus = (0..libc::CPU_SETSIZE as usize)
            .filter(|&i| libc::CPU_ISSET(i, &set))
            .collect();
        Kernel {
            policy,
            priority: param.sched_priority,
            cpus,
        }
    }
}

/// KiB of locked memory of this process (VmLck in /proc/self/status).
fn vmlck_kib() -> u64 {
    let status = std::fs::read_to_string("/proc/self/status").unwrap();
    status
        .lines()
        .find_map(|l| l.strip_prefix("VmLck:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
        .unwrap()
}

/// Growth of VmLck (KiB) when a fresh 8 MiB anonymous mapping is made:
/// 8192 under `mlockall(MCL_FUTURE)`, 0 otherwise.
fn vmlck_growth_of_a_new_mapping() -> u64 {
    const LEN: usize = 8 << 20;
    let before = vmlck_kib();
    // SAFETY: a private anonymous mapping, unmapped below, never dereferenced.
    let p = unsafe {
        libc::mmap(
            std::ptr::null_mut(),
            LEN,
            libc::PROT_READ | libc::PROT_WRITE,
            libc::MAP_PRIVATE | libc::MAP_ANONYMOUS,
            -1,
            0,
        )
    };
    assert_ne!(p, libc::MAP_FAILED);
    let after = vmlck_kib();
    // SAFETY: `p` is the mapping of LEN bytes made above.
    assert_eq!(unsafe { libc::munmap(p, LEN) }, 0);
    after.saturating_sub(before)
}

fn explained(applied: &RtApplied, prefix: &str) -> Option<String> {
    applied
        .not_applied
        .iter()
        .find(|m| m.starts_with(prefix))
        .cloned()
}

#[test]
fn full_request_takes_effect_as_root_or_is_explained() {
    let req = RtRequest {
        core: Some(CORE),
        priority: Some(PRIORITY),
        mlockall: true,
        prefault_stack_kib: 128,
    };
    // A thread of its own: SCHED_FIFO and the pinning end with it, and the
    // harness threads never run at a real-time priority.
    let allowed_before = kernel_view().cpus;
    let (applied, kernel) = std::thread::Builder::new()
        .stack_size(1024 * 1024)
        .spawn(move || {
            let applied = apply(&req);
            (applied, kernel_view())
        })
        .unwrap()
        .join()
        .unwrap();
    // SAFETY: geteuid has no preconditions.
    let root = unsafe { libc::geteuid() } == 0;
    let locked_kib = vmlck_kib();
    let future_kib = vmlck_growth_of_a_new_mapping();
    let fifo = kernel.policy == libc::SCHED_FIFO && kernel.priority == i32::from(PRIORITY);
    let pinned = kernel.cpus == [CORE];
    let why_fifo = explained(&applied, &format!("SCHED_FIFO {PRIORITY}: "));
    let why_pin = explained(&applied, &format!("pin to core {CORE}: "));
    let why_lock = explained(&applied, "mlockall: ");
    let all = format!("root {root}, {applied:?}, kernel {kernel:?}, VmLck {locked_kib} kB");

    // The record is the kernel's view, whoever runs the test.
    assert_eq!(
        applied.policy == "SCHED_FIFO" && applied.priority == Some(PRIORITY),
        fifo,
        "{all}"
    );
    assert_eq!(applied.core == Some(CORE), pinned, "{all}");
    assert_eq!(applied.stack_prefaulted_kib, 128, "{all}");
    assert!(
        serde_json::to_string(&applied)
            .unwrap()
            .contains("\"not_applied\"")
    );

    // Pinning to a core of the allowed set needs no privilege.
    if allowed_before.contains(&CORE) {
        assert!(pinned && why_pin.is_none(), "{all}");
    } else {
        let why = why_pin.unwrap_or_else(|| panic!("unexplained: {all}"));
        assert!(why.contains("core not in"), "{all}");
    }

    if root {
        // CI: everything took effect and nothing is explained away.
        assert!(applied.not_applied.is_empty(), "{all}");
        assert!(fifo, "not SCHED_FIFO {PRIORITY} as root: {all}");
        assert!(applied.mlockall, "{all}");
        assert!(locked_kib > 0, "VmLck is 0 after mlockall: {all}");
        assert_eq!(
            future_kib, 8192,
            "MCL_FUTURE did not lock a new mapping: {all}"
        );
    } else {
        // Each privileged step: took effect and unexplained, or explained
        // by its cause and without effect.
        match why_fifo {
            None => assert!(fifo, "{all}"),
            Some(why) => {
                assert!(!fifo && kernel.policy == libc::SCHED_OTHER, "{all}");
                assert!(
                    why.contains("EPERM") && why.contains("RLIMIT_RTPRIO"),
                    "{all}"
                );
            }
        }
        match why_lock {
            None => assert!(
                applied.mlockall && locked_kib > 0 && future_kib == 8192,
                "{all}"
            ),
            Some(why) => {
                assert!(!applied.mlockall && future_kib == 0, "{all}");
                assert!(
                    why.contains("RLIMIT_MEMLOCK") || why.contains("CAP_IPC_LOCK"),
                    "{all}"
                );
            }
        }
    }
    // The harness thread never left SCHED_OTHER.
    assert_eq!(kernel_view().policy, libc::SCHED_OTHER);
}
