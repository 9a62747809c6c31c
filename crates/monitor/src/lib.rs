//! `telepass monitor`: a live terminal dashboard of a deployment, built only
//! from what its processes publish on iceoryx2 (heartbeats on `status`,
//! interval statistics on `stats`).
//!
//! - [`model`]: samples in, a view of the deployment out (pure).
//! - [`source`]: the subscriptions, attached when the namespace appears.
//! - [`ui`]: the 80×24 screen, also as text.
//!
//! [`run`] is the interactive loop, [`snapshot`] one view for `--once`.

pub mod error;
pub mod keys;
pub mod model;
pub mod source;
pub mod ui;

use std::time::{Duration, Instant};

pub use error::MonitorError;
pub use model::Deployment;
pub use source::Source;
pub use ui::{View, screen_text};

/// How often the screen is redrawn at most (the 4 Hz floor is the
/// default `--interval`; drawing faster only costs the monitor's own CPU).
pub const MIN_INTERVAL: Duration = Duration::from_millis(50);

/// Runs the dashboard until `q`, Esc, Ctrl-C, SIGINT/SIGTERM or SIGHUP.
/// `p` (or space) freezes the screen while the model keeps reading, so
/// nothing is missed when it resumes.
pub fn run(namespace: &str, interval: Duration) -> Result<(), MonitorError> {
    let interval = interval.max(MIN_INTERVAL);
    rt::signals::install_with_hangup();
    let mut source = Source::new(namespace);
    let mut live = Deployment::new(namespace);
    let mut frozen: Option<(Deployment, u64)> = None;
    let mut term = ratatui::try_init()?;
    let result = (|| -> Result<(), MonitorError> {
        loop {
            let attached = source.poll(&mut live)?;
            let view = View {
                attached,
                paused: frozen.is_some(),
                interval_ms: interval.as_millis() as u64,
            };
            let now = rt::now_ns();
            term.draw(|f| match &frozen {
                Some((d, t)) => ui::draw(f, d, *t, &view),
                None => ui::draw(f, &live, now, &view),
            })?;
            let next = Instant::now() + interval;
            while let Some(left) = next.checked_duration_since(Instant::now()) {
                if rt::signals::stop_requested() {
                    return Ok(());
                }
                match keys::wait_key(left.min(Duration::from_millis(100))) {
                    Err(keys::Gone) => return Ok(()),
                    Ok(Some(keys::Key::Quit)) => return Ok(()),
                    Ok(Some(keys::Key::Pause)) => {
                        frozen = match frozen {
                            Some(_) => None,
                            None => Some((live.clone(), rt::now_ns())),
                        };
                        break;
                    }
                    Ok(_) => {}
                }
            }
        }
    })();
    // A terminal that is gone cannot be restored; that is no failure.
    let _ = ratatui::try_restore();
    result
}

/// One view for `--once`: waits up to `wait` for the namespace, then reads
/// for `interval`, and for at least the half rate window a loop rate needs
/// (see [`model::RATE_WINDOW_NS`]).
pub fn snapshot(
    namespace: &str,
    interval: Duration,
    wait: Duration,
) -> Result<(Deployment, u64), MonitorError> {
    let mut source = Source::new(namespace);
    let mut d = Deployment::new(namespace);
    let began = Instant::now();
    while !source.poll(&mut d)? {
        if began.elapsed() >= wait || rt::signals::stop_requested() {
            return Err(MonitorError::NoDeployment {
                namespace: namespace.to_string(),
                waited_s: began.elapsed().as_secs_f64(),
            });
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let read_for = interval.max(Duration::from_nanos(model::RATE_WINDOW_NS / 2) + interval / 2);
    let attached = Instant::now();
    while attached.elapsed() < read_for && !rt::signals::stop_requested() {
        std::thread::sleep(Duration::from_millis(20));
        source.poll(&mut d)?;
    }
    Ok((d, rt::now_ns()))
}
