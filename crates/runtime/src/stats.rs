//! Timing recorders of the loops and hops, and their serialisable dumps.
//!
//! Recording is allocation-free (the histograms are allocated and touched
//! before the loop starts); dumping runs after the loop. A dump keeps the
//! recorded buckets, so the supervisor can merge the histograms of a process
//! that was restarted (two incarnations) without losing the tail.

use hdrhistogram::Histogram;
use protocol::{Hop, Limits, RejectCounts, Validator};
use rt::{LatencyHistogram, Percentiles};
use serde::{Deserialize, Serialize};

use crate::RuntimeError;
use crate::live::LiveSlot;
use crate::seqmap::SeqMap;

/// Upper bounds of the histograms (values above saturate into the top bucket
/// and are counted as `saturated`).
pub const MAX_LATENCY_NS: u64 = 1_000_000_000;
pub const MAX_PERIOD_NS: u64 = 10_000_000_000;
pub const MAX_E2E_NS: u64 = 60_000_000_000;

const SIGFIGS: u8 = 3;

/// A histogram as written into a process result: percentiles plus the
/// recorded buckets `[value_ns, count]` for merging.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct HistDump {
    pub name: String,
    pub max_ns: u64,
    pub saturated: u64,
    pub percentiles_us: Percentiles,
    pub buckets: Vec<[u64; 2]>,
}

impl HistDump {
    pub fn of(h: &LatencyHistogram) -> Self {
        Self {
            name: h.name().to_string(),
            max_ns: h.max_ns(),
            saturated: h.saturated(),
            percentiles_us: h.summary_us(),
            buckets: buckets(h.histogram()),
        }
    }

    pub fn count(&self) -> u64 {
        self.percentiles_us.count
    }

    /// Rebuilds the histogram from its buckets.
    pub fn histogram(&self) -> Result<Histogram<u64>, RuntimeError> {
        let mut h = Histogram::new_with_bounds(1, self.max_ns.max(2), SIGFIGS)
            .map_err(|e| RuntimeError::Other(format!("histogram {}: {e:?}", self.name)))?;
        for [v, n] in &self.buckets {
            // Values came from a histogram with the same bounds.
            let _ = h.record_n((*v).clamp(1, self.max_ns.max(2)), *n);
        }
        Ok(h)
    }

    /// One histogram from several (e.g. the incarnations of a restarted
    /// process). `None` when `parts` is empty.
    pub fn merge(parts: &[&HistDump]) -> Result<Option<HistDump>, RuntimeError> {
        let Some(first) = parts.first() else {
            return Ok(None);
        };
        let max_ns = parts.iter().map(|d| d.max_ns).max().unwrap_or(first.max_ns);
        let mut h = Histogram::<u64>::new_with_bounds(1, max_ns.max(2), SIGFIGS)
            .map_err(|e| RuntimeError::Other(format!("histogram {}: {e:?}", first.name)))?;
        for d in parts {
            for [v, n] in &d.buckets {
                let _ = h.record_n((*v).clamp(1, max_ns.max(2)), *n);
            }
        }
        Ok(Some(HistDump {
            name: first.name.clone(),
            max_ns,
            saturated: parts.iter().map(|d| d.saturated).sum(),
            percentiles_us: percentiles_us(&h),
            buckets: buckets(&h),
        }))
    }
}

fn buckets(h: &Histogram<u64>) -> Vec<[u64; 2]> {
    h.iter_recorded()
        .map(|v| [v.value_iterated_to(), v.count_at_value()])
        .collect()
}

/// The same summary as `rt::LatencyHistogram::summary_us`, for a bare histogram.
pub fn percentiles_us(h: &Histogram<u64>) -> Percentiles {
    let q = |quantile: f64| h.value_at_quantile(quantile) as f64 / 1e3;
    Percentiles {
        p50: q(0.5),
        p90: q(0.9),
        p99: q(0.99),
        p999: q(0.999),
        p9999: q(0.9999),
        max: h.max() as f64 / 1e3,
        min: h.min() as f64 / 1e3,
        mean: h.mean() / 1e3,
        count: h.len(),
    }
}

/// A histogram created and fully touched now, so recording never faults a page.
pub fn new_hist(name: &str, max_ns: u64) -> Result<LatencyHistogram, RuntimeError> {
    let mut h = LatencyHistogram::new(name, max_ns)?;
    h.reset();
    Ok(h)
}

/// A whole-run histogram, optionally mirrored into a live interval
/// histogram (see [`crate::live`]). Recording never allocates.
#[derive(Debug)]
pub struct Hist {
    cum: LatencyHistogram,
    live: Option<LiveSlot>,
}

impl Hist {
    pub fn new(name: &str, max_ns: u64) -> Result<Self, RuntimeError> {
        Ok(Self {
            cum: new_hist(name, max_ns)?,
            live: None,
        })
    }

    #[inline]
    pub fn record(&mut self, value_ns: u64) {
        self.cum.record(value_ns);
        if let Some(l) = &self.live {
            l.record(value_ns);
        }
    }

    /// Everything recorded in the run.
    pub fn cum(&self) -> &LatencyHistogram {
        &self.cum
    }

    pub(crate) fn attach(&mut self, slot: LiveSlot) {
        self.live = Some(slot);
    }
}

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
    pub fn new(role: &str) -> Result<Self, RuntimeError> {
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

/// Rejections per reason, as written into a result.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Rejects {
    pub non_finite: u64,
    pub out_of_range: u64,
    pub seq_backwards: u64,
    pub duplicate: u64,
    pub bad_mode: u64,
}

impl From<&RejectCounts> for Rejects {
    fn from(c: &RejectCounts) -> Self {
        Self {
            non_finite: c.non_finite,
            out_of_range: c.out_of_range,
            seq_backwards: c.seq_backwards,
            duplicate: c.duplicate,
            bad_mode: c.bad_mode,
        }
    }
}

impl Rejects {
    pub fn total(&self) -> u64 {
        self.non_finite + self.out_of_range + self.seq_backwards + self.duplicate + self.bad_mode
    }

    pub fn add(&mut self, o: &Rejects) {
        self.non_finite += o.non_finite;
        self.out_of_range += o.out_of_range;
        self.seq_backwards += o.seq_backwards;
        self.duplicate += o.duplicate;
        self.bad_mode += o.bad_mode;
    }
}

/// Receiving end of one hop: validation, IPC latency, and every sequence
/// number received (before validation: what arrived, not what was used).
#[derive(Debug)]
pub struct RxHop {
    pub hop: Hop,
    pub validator: Validator,
    pub limits: Limits,
    pub received: u64,
    pub receive_errors: u64,
    pub seen: SeqMap,
    latency: Hist,
}

impl RxHop {
    /// `seq_capacity`: highest sequence number the run can carry (see
    /// [`SeqMap::capacity_for`]).
    pub fn new(hop: Hop, seq_capacity: u64) -> Result<Self, RuntimeError> {
        Ok(Self {
            hop,
            validator: Validator::new(),
            limits: Limits::default(),
            received: 0,
            receive_errors: 0,
            seen: SeqMap::new(seq_capacity),
            latency: Hist::new(&format!("{}_latency", hop.name()), MAX_PERIOD_NS)?,
        })
    }

    /// Counts a sample that arrived and records its sequence number.
    #[inline]
    pub fn on_receive(&mut self, seq: u64) {
        self.received += 1;
        self.seen.mark(seq);
    }

    /// IPC latency of an accepted sample: receive time − the stamp of its
    /// last transmission (the shim's tx stamp, or the sender's send time).
    #[inline]
    pub fn record_latency(&mut self, rx_ns: u64, tx_ns: u64) {
        self.latency.record(rx_ns.saturating_sub(tx_ns));
    }

    pub fn latency(&self) -> &LatencyHistogram {
        self.latency.cum()
    }

    pub fn latency_mut(&mut self) -> &mut Hist {
        &mut self.latency
    }

    pub fn dump(&self) -> HopRx {
        HopRx {
            hop: self.hop.name().to_string(),
            received: self.received,
            accepted: self.validator.accepted(),
            rejected: self.validator.counts().total(),
            rejects: Rejects::from(self.validator.counts()),
            receive_errors: self.receive_errors,
            latency: HistDump::of(self.latency.cum()),
        }
    }
}

/// [`RxHop`] after the run.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct HopRx {
    pub hop: String,
    pub received: u64,
    pub accepted: u64,
    pub rejected: u64,
    pub rejects: Rejects,
    pub receive_errors: u64,
    pub latency: HistDump,
}

/// Sending end of one hop.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct HopTx {
    pub hop: String,
    pub sent: u64,
    /// Loans or sends iceoryx2 refused (the sample was not sent).
    pub send_errors: u64,
}

impl HopTx {
    pub fn new(hop: Hop) -> Self {
        Self {
            hop: hop.name().to_string(),
            ..Self::default()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dump_round_trips_and_merges() {
        let mut a = new_hist("x", MAX_LATENCY_NS).unwrap();
        let mut b = new_hist("x", MAX_LATENCY_NS).unwrap();
        for v in 1..=1000u64 {
            a.record(v * 1000);
        }
        b.record(5_000_000);
        let da = HistDump::of(&a);
        assert_eq!(da.count(), 1000);
        let back = da.histogram().unwrap();
        assert_eq!(back.len(), 1000);
        assert_eq!(percentiles_us(&back), da.percentiles_us);
        let m = HistDump::merge(&[&da, &HistDump::of(&b)]).unwrap().unwrap();
        assert_eq!(m.count(), 1001);
        assert!(
            (m.percentiles_us.max - 5000.0).abs() < 5.0,
            "{:?}",
            m.percentiles_us
        );
        assert!(HistDump::merge(&[]).unwrap().is_none());
    }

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
