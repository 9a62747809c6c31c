//! Staleness watchdog shared by both sides: when the peer's samples are older
//! than the timeout, the received value is ramped to zero (master) or the
//! side enters its safe state (slave); it clears as soon as a sample arrives.

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Watchdog {
    timeout_s: f64,
    ramp_s: f64,
    last_heard_s: Option<f64>,
    /// Multiplier on the held value, 1 = fresh, 0 = fully ramped out.
    factor: f64,
}

impl Watchdog {
    pub fn new(timeout_s: f64, ramp_s: f64) -> Self {
        Self {
            timeout_s,
            ramp_s,
            last_heard_s: None,
            factor: 1.0,
        }
    }

    pub fn heard(&mut self, t_s: f64) {
        self.last_heard_s = Some(t_s);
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
        if self.tripped_at(t_s) {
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
        let mut w = Watchdog::new(0.5, 0.2);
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
}
