//! The SDK's log (`tracing`) as `viewer: foxglove: …` lines on stdout: how
//! the server says it dropped a client, refused a handshake, threw away a
//! client's garbage or a slow client's oldest messages. At most one line a
//! second per place in the SDK that logs, with a count of what was held
//! back, so a client sending garbage in a loop cannot flood the terminal.

use std::collections::HashMap;
use std::fmt::Write as _;
use std::io::Write as _;
use std::sync::Mutex;
use std::time::{Duration, Instant};

use tracing::field::{Field, Visit};
use tracing::span::{Attributes, Id, Record};
use tracing::{Event, Level, Metadata, Subscriber, callsite};

const EVERY: Duration = Duration::from_secs(1);

#[derive(Default)]
struct Lines {
    seen: Mutex<HashMap<callsite::Identifier, (Instant, u64)>>,
}

struct Text(String);

impl Visit for Text {
    fn record_str(&mut self, field: &Field, value: &str) {
        self.add(field, value);
    }

    fn record_debug(&mut self, field: &Field, value: &dyn std::fmt::Debug) {
        self.add(field, &format!("{value:?}"));
    }
}

impl Text {
    fn add(&mut self, field: &Field, value: &str) {
        if !self.0.is_empty() {
            self.0.push(' ');
        }
        if field.name() == "message" {
            self.0.push_str(value);
        } else {
            let _ = write!(self.0, "{}={value}", field.name());
        }
    }
}

impl Subscriber for Lines {
    fn enabled(&self, m: &Metadata<'_>) -> bool {
        *m.level() <= Level::INFO && m.target().starts_with("foxglove")
    }

    fn new_span(&self, _: &Attributes<'_>) -> Id {
        Id::from_u64(1)
    }

    fn record(&self, _: &Id, _: &Record<'_>) {}

    fn record_follows_from(&self, _: &Id, _: &Id) {}

    fn event(&self, e: &Event<'_>) {
        let now = Instant::now();
        let held = {
            let Ok(mut seen) = self.seen.lock() else {
                return;
            };
            let entry = seen
                .entry(e.metadata().callsite())
                .or_insert((now - EVERY, 0));
            if now.duration_since(entry.0) < EVERY {
                entry.1 += 1;
                return;
            }
            entry.0 = now;
            std::mem::take(&mut entry.1)
        };
        let mut text = Text(String::new());
        e.record(&mut text);
        let level = e.metadata().level().as_str().to_ascii_lowercase();
        let more = if held > 0 {
            format!(" (and {held} more like it in the last second)")
        } else {
            String::new()
        };
        // A closed stdout must not take the server down.
        let _ = writeln!(
            std::io::stdout().lock(),
            "viewer: foxglove {level}: {}{more}",
            text.0
        );
    }

    fn enter(&self, _: &Id) {}

    fn exit(&self, _: &Id) {}
}

/// Installs the lines as the process's tracing subscriber (once; a second
/// call, or another subscriber already there, changes nothing).
pub fn install() {
    let _ = tracing::subscriber::set_global_default(Lines::default());
}
