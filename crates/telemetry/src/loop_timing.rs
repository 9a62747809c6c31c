//! Per-cycle timing of a periodic loop, with cyclictest's definitions:
//! wake-up latency (wake − the deadline slept for), execution time (wake →
//! the end of the cycle's work, see the loops' docs for what that includes),
//! period (wake − previous wake), and missed deadlines.

use serde::{Deserialize, Serialize};

use crate::TelemetryError;
use crate::hist::{HistDump, MAX_LATENCY_NS, MAX_PERIOD_NS};
use crate::live::Hist;
use rt::LatencyHistogram;

/// Per-cycle timing of a periodic loop (cyclictest's definitions).
#[derive(Debug)]
pub struct LoopRecorder {
    wakeup: Hist,
    exec: Hist,
    period: Hist,
    cycles: u64,
    missed: u64,
    first_woke_ns: u64,
    last_woke_ns: u64,
}

impl LoopRecorder {
    pub fn new(role: &str) -> Result<Self, TelemetryError> {
        Ok(Self {
            wakeup: Hist::new(&format!("{role}_wakeup_latency"), MAX_LATENCY_NS)?,
            exec: Hist::new(&format!("{role}_exec_time"), MAX_LATENCY_NS)?,
            period: Hist::new(&format!("{role}_period"), MAX_PERIOD_NS)?,
            cycles: 0,
            missed: 0,
            first_woke_ns: 0,
            last_woke_ns: 0,
        })
    }

    /// A cycle woke at `woke_ns` for `deadline_ns`, after `missed` skipped deadlines.
    #[inline]
    pub fn on_wake(&mut self, deadline_ns: u64, woke_ns: u64, missed: u64) {
        self.wakeup.record(woke_ns.saturating_sub(deadline_ns));
        if self.cycles == 0 {
            self.first_woke_ns = woke_ns;
        } else {
            self.period
                .record(woke_ns.saturating_sub(self.last_woke_ns));
        }
        self.last_woke_ns = woke_ns;
        self.cycles += 1;
        self.missed += missed;
    }

    /// The cycle that woke at `woke_ns` finished its work at `done_ns`.
    #[inline]
    pub fn on_done(&mut self, woke_ns: u64, done_ns: u64) {
        self.exec.record(done_ns.saturating_sub(woke_ns));
    }

    pub fn cycles(&self) -> u64 {
        self.cycles
    }

    pub fn missed(&self) -> u64 {
        self.missed
    }

    pub fn hists(&self) -> [&LatencyHistogram; 3] {
        [self.wakeup.cum(), self.exec.cum(), self.period.cum()]
    }

    pub fn hists_mut(&mut self) -> [&mut Hist; 3] {
        [&mut self.wakeup, &mut self.exec, &mut self.period]
    }

    pub fn dump(&self) -> LoopTiming {
        let span_s = self.last_woke_ns.saturating_sub(self.first_woke_ns) as f64 * 1e-9;
        LoopTiming {
            cycles: self.cycles,
            missed_deadlines: self.missed,
            rate_hz: if self.cycles > 1 && span_s > 0.0 {
                (self.cycles - 1) as f64 / span_s
            } else {
                0.0
            },
            first_wake_ns: self.first_woke_ns,
            last_wake_ns: self.last_woke_ns,
            wakeup_latency: HistDump::of(self.wakeup.cum()),
            exec_time: HistDump::of(self.exec.cum()),
            period: HistDump::of(self.period.cum()),
        }
    }
}

/// [`LoopRecorder`] after the run.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct LoopTiming {
    pub cycles: u64,
    pub missed_deadlines: u64,
    /// (cycles − 1) / (last wake − first wake).
    pub rate_hz: f64,
    pub first_wake_ns: u64,
    pub last_wake_ns: u64,
    pub wakeup_latency: HistDump,
    pub exec_time: HistDump,
    pub period: HistDump,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn loop_recorder_rate_and_missed() {
        let mut r = LoopRecorder::new("t").unwrap();
        for k in 0..11u64 {
            let deadline = 1_000_000_000 + k * 1_000_000;
            r.on_wake(deadline, deadline + 20_000, u64::from(k == 5));
            r.on_done(deadline + 20_000, deadline + 50_000);
        }
        let d = r.dump();
        assert_eq!(d.cycles, 11);
        assert_eq!(d.missed_deadlines, 1);
        assert!((d.rate_hz - 1000.0).abs() < 1e-6, "{}", d.rate_hz);
        assert_eq!(d.period.count(), 10);
        assert!((d.wakeup_latency.percentiles_us.p50 - 20.0).abs() < 0.1);
        assert!((d.exec_time.percentiles_us.max - 30.0).abs() < 0.1);
    }
}
