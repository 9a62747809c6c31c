//! mlockall is process-wide, so it is exercised here, in a test binary of its own.

use rt::{RtRequest, apply};

#[test]
fn full_request_is_applied_or_explained() {
    let req = RtRequest {
        core: Some(0),
        priority: Some(5),
        mlockall: true,
        prefault_stack_kib: 128,
    };
    let applied = std::thread::Builder::new()
        .stack_size(1024 * 1024)
        .spawn(move || apply(&req))
        .unwrap()
        .join()
        .unwrap();
    // Every requested step either shows in the read-back record or is explained.
    let explained = |prefix: &str| applied.not_applied.iter().any(|m| m.starts_with(prefix));
    assert!(applied.mlockall || explained("mlockall: "), "{applied:?}");
    assert!(
        applied.core == Some(0) || explained("pin to core 0: "),
        "{applied:?}"
    );
    assert!(
        (applied.policy == "SCHED_FIFO" && applied.priority == Some(5))
            || explained("SCHED_FIFO 5: "),
        "{applied:?}"
    );
    assert_eq!(applied.stack_prefaulted_kib, 128);
    if applied.mlockall {
        // Locked memory shows in /proc as VmLck.
        let status = std::fs::read_to_string("/proc/self/status").unwrap();
        let vmlck_kib: u64 = status
            .lines()
            .find_map(|l| l.strip_prefix("VmLck:"))
            .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
            .unwrap();
        assert!(vmlck_kib > 0, "VmLck is 0 after mlockall");
    }
    let json = serde_json::to_string(&applied).unwrap();
    assert!(json.contains("\"not_applied\""));
}
