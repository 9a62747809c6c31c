//! Small pieces every harness-less bench needs (included with `mod common;`).

#![allow(dead_code)] // each bench uses a subset

use std::time::SystemTime;

/// A sysfs/procfs file's trimmed contents, or "" when unreadable.
pub fn read_trim(path: &str) -> String {
    std::fs::read_to_string(path)
        .map(|s| s.trim().to_owned())
        .unwrap_or_default()
}

/// Online CPUs (not the calling thread's mask, which pinning narrows).
pub fn online_cpus() -> usize {
    // SAFETY: sysconf takes a constant and has no other effect.
    let n = unsafe { libc::sysconf(libc::_SC_NPROCESSORS_ONLN) };
    usize::try_from(n).unwrap_or(1).max(1)
}

/// UTC ISO-8601 from the system clock (days-to-civil, Howard Hinnant).
pub fn utc_now() -> String {
    let secs = SystemTime::now()
        .duration_since(SystemTime::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs()) as i64;
    let (days, rem) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}Z",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60
    )
}

/// Removes what a telepass namespace left behind (dead nodes, then, once no
/// node is listed, its management segment and prefixed files) and returns
/// the files that were still there before, for the bench's JSON.
pub fn cleanup_namespace(ns: &str) -> Vec<String> {
    let left = protocol::namespace_leftovers(ns)
        .unwrap_or_default()
        .iter()
        .map(|p| p.display().to_string())
        .collect();
    let _ = protocol::cleanup_namespace(ns);
    left
}
