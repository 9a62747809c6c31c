//! iceoryx2's log, as the bridge's own lines on stderr.
//!
//! The link reports what goes wrong through iceoryx2's logger. Warnings and
//! errors become `bridge: iceoryx2: …` lines; one of them gets a line of its
//! own: a peer offering one of our services with other sample types (a
//! telepass of another wire version, say `FeedbackSample::v1` against
//! `::v2`). The tunnel keys each service's channel by its types, so such a
//! peer's samples never reach a local subscriber; the line says so plainly.

use std::sync::atomic::{AtomicU64, Ordering};

use iceoryx2_log::{Log, LogLevel};

/// What the resolver says of a service a peer offers with other types.
const OTHER_TYPES: &str = " has other types on a peer";

/// What the carrier says when a frame arrives while its inbox (64 frames)
/// is full: the frame is gone.
const INBOX_FULL: &str = "inbox is full";

/// Type errors reported so far (the run loop reads it for its summary).
pub static TYPE_ERRORS: AtomicU64 = AtomicU64::new(0);
/// Inbound frames the carrier dropped and not yet reported; the run loop
/// reports them once a second instead of one line each.
pub static INBOX_DROPS: AtomicU64 = AtomicU64::new(0);

#[derive(Debug)]
struct BridgeLog;

static LOGGER: BridgeLog = BridgeLog;

impl Log for BridgeLog {
    fn log(
        &self,
        log_level: LogLevel,
        _origin: core::fmt::Arguments,
        formatted_message: core::fmt::Arguments,
    ) {
        if (log_level as u8) < (LogLevel::Warn as u8) {
            return;
        }
        let text = formatted_message.to_string();
        if text.contains(INBOX_FULL) {
            INBOX_DROPS.fetch_add(1, Ordering::Relaxed);
            return;
        }
        eprintln!("bridge: iceoryx2: {}", text.replace('\n', " "));
        if let Some(line) = type_error_line(&text) {
            TYPE_ERRORS.fetch_add(1, Ordering::Relaxed);
            eprintln!("{line}");
        }
    }
}

/// The plain type-error line for a resolver warning, if it is one.
pub fn type_error_line(message: &str) -> Option<String> {
    let at = message.find(OTHER_TYPES)?;
    let service = message[..at].trim_start_matches("Service ").trim();
    Some(format!(
        "bridge: type error: a peer offers {service} with other sample types than this \
         host (another telepass wire version?): none of its samples is delivered here"
    ))
}

/// Installs the logger (once per process) and lets warnings through.
pub fn install() {
    iceoryx2_log::set_logger(&LOGGER);
    iceoryx2_log::set_log_level(LogLevel::Warn);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_resolver_warning_becomes_a_type_error() {
        let line = type_error_line(
            "Service ns/feedback/slave_to_master has other types on a peer, samples cannot be \
             exchanged with it",
        )
        .unwrap();
        assert!(line.contains("ns/feedback/slave_to_master"), "{line}");
        assert!(line.starts_with("bridge: type error:"), "{line}");
        assert!(type_error_line("Failed to send a frame").is_none());
    }
}
