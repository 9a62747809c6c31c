//! How the data path sleeps and is woken.
//!
//! It waits in `ppoll(2)` on file descriptors with a `timespec` timeout:
//! an eventfd (the bridge's own threads: a crossing opened or closed, its
//! own heartbeat, stop) and the listeners of the wake services it creates
//! for the services that cross (`protocol::services::bridge_wake_service`;
//! a publisher that finds one notifies it after each sample). Not
//! iceoryx2's `Listener::timed_wait`: it waits with a socket receive
//! timeout, which the kernel rounds up to its tick (4 ms at HZ=250).

use std::io;
use std::os::fd::{AsRawFd, FromRawFd, OwnedFd, RawFd};
use std::time::Duration;

use iceoryx2::node::Node;
use iceoryx2::port::listener::Listener;
use iceoryx2::prelude::{FileDescriptorBased, ServiceName};

use crate::crossing::S;
use crate::error::BridgeError;

/// A counter other threads of the bridge ring to wake the data path.
#[derive(Debug)]
pub(crate) struct Bell(OwnedFd);

impl Bell {
    pub(crate) fn new() -> io::Result<Self> {
        // SAFETY: eventfd takes plain integers and returns a new descriptor or -1.
        let fd = unsafe { libc::eventfd(0, libc::EFD_NONBLOCK | libc::EFD_CLOEXEC) };
        if fd < 0 {
            return Err(io::Error::last_os_error());
        }
        // SAFETY: fd is a fresh descriptor nothing else owns.
        Ok(Self(unsafe { OwnedFd::from_raw_fd(fd) }))
    }

    /// Wakes the waiter (a full counter already wakes it: ignored).
    pub(crate) fn ring(&self) {
        let one: u64 = 1;
        // SAFETY: writes 8 bytes from a live u64 to our own descriptor.
        let _ = unsafe { libc::write(self.0.as_raw_fd(), (&raw const one).cast(), 8) };
    }

    /// Resets the counter after a wake-up.
    pub(crate) fn clear(&self) {
        let mut n: u64 = 0;
        // SAFETY: reads at most 8 bytes into a live u64 (non-blocking).
        let _ = unsafe { libc::read(self.0.as_raw_fd(), (&raw mut n).cast(), 8) };
    }

    pub(crate) fn fd(&self) -> RawFd {
        self.0.as_raw_fd()
    }
}

/// Waits until one of `fds` is readable or `timeout` passed; the number
/// of ready descriptors (0: the timeout, or a signal interrupted the wait).
pub(crate) fn wait(fds: &mut [libc::pollfd], timeout: Duration) -> io::Result<usize> {
    let ts = libc::timespec {
        tv_sec: timeout.as_secs().min(i64::MAX as u64) as libc::time_t,
        tv_nsec: timeout.subsec_nanos() as libc::c_long,
    };
    // SAFETY: fds is a live, writable slice of pollfd of the given length,
    // ts a live timespec, and a null sigmask leaves the mask as it is.
    let n = unsafe {
        libc::ppoll(
            fds.as_mut_ptr(),
            fds.len() as libc::nfds_t,
            &ts,
            std::ptr::null(),
        )
    };
    match n {
        n if n >= 0 => Ok(n as usize),
        _ => match io::Error::last_os_error() {
            e if e.kind() == io::ErrorKind::Interrupted => Ok(0),
            e => Err(e),
        },
    }
}

/// A pollfd waiting for input on `fd`.
pub(crate) fn readable(fd: RawFd) -> libc::pollfd {
    libc::pollfd {
        fd,
        events: libc::POLLIN,
        revents: 0,
    }
}

/// The wake listeners of `services` (full names), each service created if
/// no process has opened it yet.
pub(crate) fn listeners(
    node: &Node<S>,
    services: &[String],
) -> Result<Vec<Listener<S>>, BridgeError> {
    services
        .iter()
        .map(|s| {
            let name = protocol::services::bridge_wake_service(s);
            let fail = |e: &dyn std::fmt::Debug| BridgeError::Wake(format!("{name}: {e:?}"));
            let service_name = ServiceName::new(&name).map_err(|e| fail(&e))?;
            node.service_builder(&service_name)
                .event()
                .open_or_create()
                .map_err(|e| fail(&e))?
                .listener_builder()
                .create()
                .map_err(|e| fail(&e))
        })
        .collect()
}

/// The descriptor a listener becomes readable on.
pub(crate) fn listener_fd(l: &Listener<S>) -> RawFd {
    // SAFETY: the descriptor stays open as long as the listener, which the
    // data path holds for as long as it polls on it.
    unsafe { l.file_descriptor().native_handle() }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_rung_bell_wakes_a_wait_at_once_and_a_quiet_one_times_out() {
        let bell = Bell::new().unwrap();
        let mut fds = [readable(bell.fd())];
        let t0 = std::time::Instant::now();
        assert_eq!(wait(&mut fds, Duration::from_millis(2)).unwrap(), 0);
        assert!(
            t0.elapsed() >= Duration::from_millis(2),
            "{:?}",
            t0.elapsed()
        );
        bell.ring();
        let t0 = std::time::Instant::now();
        assert_eq!(wait(&mut fds, Duration::from_secs(5)).unwrap(), 1);
        assert!(t0.elapsed() < Duration::from_millis(100));
        bell.clear();
        fds[0].revents = 0;
        assert_eq!(wait(&mut fds, Duration::ZERO).unwrap(), 0);
    }
}
