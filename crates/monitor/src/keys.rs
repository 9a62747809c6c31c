//! Keys from the terminal, read straight from stdin (raw mode is on).
//!
//! Not crossterm's event reader: when the terminal hangs up (ssh drops,
//! tmux is killed) stdin reads end-of-file for ever, and crossterm 0.29
//! loops on that inside `poll` (it retries a zero-length read), so the
//! monitor would spin instead of exiting. Here a hang-up is an answer.

use std::time::Duration;

/// What a key press asks for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Key {
    Quit,
    Pause,
    Other,
}

/// The terminal is gone (hang-up, closed input, read error).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Gone;

/// The meaning of one read's bytes: q, Esc (alone, not an escape
/// sequence) or Ctrl-C quit; p or space pause.
pub fn decode(bytes: &[u8]) -> Key {
    match bytes {
        [b'q'] | [b'Q'] | [0x1b] | [0x03] => Key::Quit,
        [b'p'] | [b'P'] | [b' '] => Key::Pause,
        _ => Key::Other,
    }
}

/// Waits up to `timeout` for input on stdin.
pub fn wait_key(timeout: Duration) -> Result<Option<Key>, Gone> {
    let mut fds = libc::pollfd {
        fd: libc::STDIN_FILENO,
        events: libc::POLLIN,
        revents: 0,
    };
    let ms = i32::try_from(timeout.as_millis()).unwrap_or(i32::MAX);
    // SAFETY: one valid pollfd.
    let n = unsafe { libc::poll(&mut fds, 1, ms) };
    if n < 0 {
        // EINTR (a signal, e.g. SIGWINCH or SIGTERM): the caller looks again.
        return Ok(None);
    }
    if fds.revents & (libc::POLLHUP | libc::POLLERR | libc::POLLNVAL) != 0 {
        return Err(Gone);
    }
    if n == 0 || fds.revents & libc::POLLIN == 0 {
        return Ok(None);
    }
    let mut buf = [0u8; 64];
    // SAFETY: reads at most buf.len() bytes into buf.
    let got = unsafe { libc::read(libc::STDIN_FILENO, buf.as_mut_ptr().cast(), buf.len()) };
    match usize::try_from(got) {
        Ok(0) | Err(_) => Err(Gone),
        Ok(n) => Ok(Some(decode(&buf[..n.min(buf.len())]))),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys() {
        assert_eq!(decode(b"q"), Key::Quit);
        assert_eq!(decode(&[0x1b]), Key::Quit);
        assert_eq!(decode(&[0x03]), Key::Quit);
        assert_eq!(decode(b"p"), Key::Pause);
        assert_eq!(decode(b" "), Key::Pause);
        // An arrow key is an escape sequence, not Esc.
        assert_eq!(decode(b"\x1b[A"), Key::Other);
        assert_eq!(decode(b"x"), Key::Other);
    }
}
