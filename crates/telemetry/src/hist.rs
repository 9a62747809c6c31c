//! Whole-run histograms of the loops and hops, and their serialisable dumps.
//!
//! Recording is allocation-free (the histograms are allocated and touched
//! before the loop starts); dumping runs after the loop. A dump keeps the
//! recorded buckets, so the supervisor can merge the histograms of a process
//! that was restarted (two incarnations) without losing the tail.

use hdrhistogram::Histogram;
use rt::hist::percentiles_us;
use rt::{LatencyHistogram, Percentiles};
use serde::{Deserialize, Serialize};

use crate::TelemetryError;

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
    pub fn histogram(&self) -> Result<Histogram<u64>, TelemetryError> {
        let mut h = Histogram::new_with_bounds(1, self.max_ns.max(2), SIGFIGS)
            .map_err(|e| TelemetryError::Histogram(format!("{}: {e:?}", self.name)))?;
        for [v, n] in &self.buckets {
            // Values came from a histogram with the same bounds.
            let _ = h.record_n((*v).clamp(1, self.max_ns.max(2)), *n);
        }
        Ok(h)
    }

    /// One histogram from several (e.g. the incarnations of a restarted
    /// process). `None` when `parts` is empty.
    pub fn merge(parts: &[&HistDump]) -> Result<Option<HistDump>, TelemetryError> {
        let Some(first) = parts.first() else {
            return Ok(None);
        };
        let max_ns = parts.iter().map(|d| d.max_ns).max().unwrap_or(first.max_ns);
        let mut h = Histogram::<u64>::new_with_bounds(1, max_ns.max(2), SIGFIGS)
            .map_err(|e| TelemetryError::Histogram(format!("{}: {e:?}", first.name)))?;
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

/// A histogram created and fully touched now, so recording never faults a page.
pub fn new_hist(name: &str, max_ns: u64) -> Result<LatencyHistogram, TelemetryError> {
    let mut h = LatencyHistogram::new(name, max_ns)?;
    h.reset();
    Ok(h)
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
}
