//! Clock domains of the start command.
//!
//! A start command carries an absolute CLOCK_MONOTONIC time. On one host
//! every process shares that clock, and the start is exact. On two hosts
//! (joined by `telepass bridge`) each kernel counts CLOCK_MONOTONIC from its
//! own boot, so the number means nothing on the far side. The command
//! therefore names its publisher's clock ([`clock_id`], a hash of the
//! kernel's boot id) and the time it was issued; a receiver on another clock
//! places the start `start_at − issued` after the moment it received the
//! command, which is late by the command's transit (the bridge's one-way
//! latency plus the receiver's 1 ms start-up poll), and says so.

use std::sync::OnceLock;

use crate::samples::ControlSample;

/// Where the kernel publishes its boot id (one per boot, shared by every
/// network namespace of that kernel).
const BOOT_ID: &str = "/proc/sys/kernel/random/boot_id";

/// Overrides the clock id, so that emulated hosts sharing one kernel (the
/// tests' network namespaces) can exercise the cross-clock path.
pub const CLOCK_ID_ENV: &str = "TELEPASS_CLOCK_ID";

/// This process's clock domain: nonzero, the same for every process on one
/// kernel. 0 is never returned (it means "unknown" on the wire).
pub fn clock_id() -> u32 {
    static ID: OnceLock<u32> = OnceLock::new();
    *ID.get_or_init(|| {
        let text = std::env::var(CLOCK_ID_ENV)
            .ok()
            .or_else(|| std::fs::read_to_string(BOOT_ID).ok())
            .unwrap_or_default();
        id_of(text.trim())
    })
}

fn id_of(text: &str) -> u32 {
    let mut h: u32 = 0x811c_9dc5;
    for b in text.bytes() {
        h ^= u32::from(b);
        h = h.wrapping_mul(0x0100_0193);
    }
    h.max(1)
}

/// The start of `c` on the receiver's clock, received at `now_ns`:
/// `(start_at_ns, translated)`. Same clock (or an unknown one): the stamp as
/// it is. Another clock: `now_ns + (start_at − issued)`.
pub fn local_start_ns(c: &ControlSample, now_ns: u64, own_clock: u32) -> (u64, bool) {
    if c.clock_id == 0 || c.clock_id == own_clock {
        (c.start_at_ns, false)
    } else {
        let lead = c.start_at_ns.saturating_sub(c.issued_ns);
        (now_ns.saturating_add(lead), true)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn start(clock_id: u32, start_at_ns: u64, issued_ns: u64) -> ControlSample {
        ControlSample {
            run_id: 1,
            command: 1,
            clock_id,
            start_at_ns,
            duration_ns: 10,
            issued_ns,
        }
    }

    #[test]
    fn the_same_clock_keeps_the_stamp_another_one_is_translated() {
        let own = 7;
        assert_eq!(
            local_start_ns(&start(7, 1_050, 1_000), 5, own),
            (1_050, false)
        );
        assert_eq!(
            local_start_ns(&start(0, 1_050, 1_000), 5, own),
            (1_050, false)
        );
        // Issued 50 ns before the start on another clock: 50 ns after receipt here.
        assert_eq!(local_start_ns(&start(9, 1_050, 1_000), 5, own), (55, true));
        // A start already due when issued starts at once.
        assert_eq!(local_start_ns(&start(9, 900, 1_000), 5, own), (5, true));
    }

    #[test]
    fn ids_are_nonzero_and_stable() {
        assert_eq!(id_of("abc"), id_of("abc"));
        assert_ne!(id_of("abc"), id_of("abd"));
        assert_ne!(clock_id(), 0);
        assert_eq!(clock_id(), clock_id());
    }
}
