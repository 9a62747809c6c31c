//! Staleness watchdog shared by both sides: when the peer's samples are older
//! than the timeout, the received value is ramped to zero (master) or the
//! side enters its safe state (slave); it clears once `recovery_samples`
//! samples have arrived since the trip (1: the first one clears it) and the
//! newest is fresh. More than one keeps a link that delivers a sample and
//! stalls again (a network session being re-established) from flapping the
//! side in and out of its safe state.

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Watchdog {
    timeout_s: f64,
    ramp_s: f64,
    last_heard_s: Option<f64>,
    /// Multiplier on the held value, 1 = fresh, 0 = fully ramped out.
    factor: f64,
    /// Samples needed after a trip to clear it (at least 1).
    recovery_samples: u32,
    /// Samples heard since the last step that found the newest one stale.
    heard_since_trip: u32,
}

impl Watchdog {
    /// A master's feedback watchdog as `[runtime]` configures it.
    pub fn feedback(rt: &config::Runtime) -> Self {
        Self::new(
            rt.feedback_timeout_s,
            rt.feedback_ramp_s,
            rt.recovery_samples,
        )
    }

    /// A slave's command watchdog as `[runtime]` configures it: it holds at
    /// once, no ramp.
    pub fn commands(rt: &config::Runtime) -> Self {
        Self::new(rt.command_timeout_s, 0.0, rt.recovery_samples)
    }

    /// `recovery_samples` below 1 counts as 1.
    pub fn new(timeout_s: f64, ramp_s: f64, recovery_samples: u32) -> Self {
        Self {
            timeout_s,
            ramp_s,
            last_heard_s: None,
            factor: 1.0,
            recovery_samples: recovery_samples.max(1),
            heard_since_trip: 0,
        }
    }

    pub fn heard(&mut self, t_s: f64) {
        self.last_heard_s = Some(t_s);
        if self.tripped() {
            self.heard_since_trip = self.heard_since_trip.saturating_add(1);
        }
    }

    /// Age of the newest sample, or -1 before the first one.
    pub fn age_s(&self, t_s: f64) -> f64 {
        self.last_heard_s.map_or(-1.0, |h| (t_s - h).max(0.0))
    }

    /// Tripped: a sample was heard once and is now older than the timeout.
    /// Before the first sample nothing is held, so there is nothing to trip.
    pub fn tripped_at(&self, t_s: f64) -> bool {
        self.last_heard_s.is_some_and(|h| t_s - h > self.timeout_s)
    }

    pub fn tripped(&self) -> bool {
        self.factor < 1.0
    }

    /// Advance the ramp and return the multiplier for the held value.
    pub fn factor(&mut self, t_s: f64, dt_s: f64) -> f64 {
        let stale = self.tripped_at(t_s);
        if stale {
            self.heard_since_trip = 0;
        }
        let recovering = self.tripped() && self.heard_since_trip < self.recovery_samples;
        if stale || recovering {
            // Stay safe: the ramp goes on until enough samples came back.
            let step = if self.ramp_s > 0.0 {
                dt_s / self.ramp_s
            } else {
                1.0
            };
            self.factor = (self.factor - step).max(0.0);
        } else {
            self.factor = 1.0;
        }
        self.factor
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ramps_to_zero_then_recovers() {
        let mut w = Watchdog::new(0.5, 0.2, 1);
        assert_eq!(w.factor(0.0, 0.001), 1.0);
        assert_eq!(w.age_s(0.0), -1.0);
        w.heard(1.0);
        assert_eq!(w.factor(1.4, 0.1), 1.0);
        assert!(!w.tripped());
        // 0.6 s after the last sample: tripped, ramping by dt/ramp per step.
        let f = w.factor(1.6, 0.1);
        assert!((f - 0.5).abs() < 1e-12, "{f}");
        assert!(w.tripped());
        assert_eq!(w.factor(1.7, 0.1), 0.0);
        assert_eq!(w.factor(1.8, 0.1), 0.0);
        w.heard(1.9);
        assert_eq!(w.factor(1.9, 0.1), 1.0);
        assert!(!w.tripped());
    }

    #[test]
    fn needs_the_configured_samples_to_clear() {
        let mut w = Watchdog::new(0.5, 0.0, 2);
        w.heard(0.0);
        assert_eq!(w.factor(0.6, 0.1), 0.0);
        // One sample after the outage: fresh, but not enough.
        w.heard(1.0);
        assert_eq!(w.factor(1.0, 0.1), 0.0);
        assert!(w.tripped());
        assert_eq!(w.factor(1.2, 0.1), 0.0);
        // The link stalls again: the count starts over.
        assert_eq!(w.factor(1.6, 0.1), 0.0);
        w.heard(2.0);
        assert_eq!(w.factor(2.0, 0.1), 0.0);
        w.heard(2.2);
        assert_eq!(w.factor(2.2, 0.1), 1.0);
        assert!(!w.tripped());
        // Cleared: the next trip needs two samples again.
        assert_eq!(w.factor(2.8, 0.1), 0.0);
        w.heard(3.0);
        assert_eq!(w.factor(3.0, 0.1), 0.0);
        w.heard(3.1);
        assert_eq!(w.factor(3.1, 0.1), 1.0);
    }

    #[test]
    fn one_recovery_sample_clears_at_once_and_zero_counts_as_one() {
        for n in [0, 1] {
            let mut w = Watchdog::new(0.5, 0.2, n);
            w.heard(0.0);
            assert!(w.factor(0.6, 0.1) < 1.0);
            w.heard(0.7);
            assert_eq!(w.factor(0.7, 0.1), 1.0);
        }
    }

    #[test]
    fn the_ramp_goes_on_while_recovering() {
        let mut w = Watchdog::new(0.5, 0.4, 3);
        w.heard(0.0);
        assert!((w.factor(0.6, 0.1) - 0.75).abs() < 1e-12);
        w.heard(0.65);
        assert!((w.factor(0.7, 0.1) - 0.5).abs() < 1e-12);
        w.heard(0.75);
        assert!((w.factor(0.8, 0.1) - 0.25).abs() < 1e-12);
        w.heard(0.85);
        assert_eq!(w.factor(0.9, 0.1), 1.0);
    }
}
