//! SIGINT/SIGTERM: one async-signal-safe handler that only sets a flag. The
//! loops poll the flag once per cycle (a relaxed atomic load, no syscall) and
//! stop cleanly, writing all outputs. iceoryx2's own handler is disabled in
//! `protocol::make_node`, so no signal is swallowed.

use std::sync::atomic::{AtomicBool, AtomicI32, Ordering};

static STOP: AtomicBool = AtomicBool::new(false);
static LAST_SIGNAL: AtomicI32 = AtomicI32::new(0);

extern "C" fn on_signal(sig: libc::c_int) {
    // Only atomics: async-signal-safe.
    LAST_SIGNAL.store(sig, Ordering::Relaxed);
    STOP.store(true, Ordering::Relaxed);
}

/// Installs the handler for SIGINT and SIGTERM (idempotent). Returns the
/// signals it could not install (should be empty).
pub fn install() -> Vec<&'static str> {
    install_for(&[(libc::SIGINT, "SIGINT"), (libc::SIGTERM, "SIGTERM")])
}

/// Also stops on SIGHUP, for interactive tools (the monitor) whose
/// terminal may go away: they still restore it and release their ports.
pub fn install_with_hangup() -> Vec<&'static str> {
    install_for(&[
        (libc::SIGINT, "SIGINT"),
        (libc::SIGTERM, "SIGTERM"),
        (libc::SIGHUP, "SIGHUP"),
    ])
}

fn install_for(signals: &[(libc::c_int, &'static str)]) -> Vec<&'static str> {
    let mut failed = Vec::new();
    for &(sig, name) in signals {
        // SAFETY: a zeroed sigaction is valid; we set a plain handler that
        // only touches atomics, with an empty mask and SA_RESTART so
        // interrupted blocking calls (e.g. waitpid) resume.
        let rc = unsafe {
            let mut sa: libc::sigaction = std::mem::zeroed();
            sa.sa_sigaction = on_signal as extern "C" fn(libc::c_int) as libc::sighandler_t;
            sa.sa_flags = libc::SA_RESTART;
            libc::sigemptyset(&mut sa.sa_mask);
            libc::sigaction(sig, &sa, std::ptr::null_mut())
        };
        if rc != 0 {
            failed.push(name);
        }
    }
    failed
}

/// Whether SIGINT/SIGTERM arrived (or [`request_stop`] was called).
#[inline]
pub fn stop_requested() -> bool {
    STOP.load(Ordering::Relaxed)
}

/// The last signal received, 0 if none.
pub fn last_signal() -> i32 {
    LAST_SIGNAL.load(Ordering::Relaxed)
}

/// Asks the loops of this process to stop, as a signal would.
pub fn request_stop() {
    STOP.store(true, Ordering::Relaxed);
}
