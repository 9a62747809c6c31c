//! Bounded, pre-allocated latency histograms, HdrHistogram interval logs and percentile tables.
//!
//! Why bounded and pre-allocated: a real-time loop must not allocate or fail while recording.
//! The histogram's whole bucket array is allocated at creation for `1 ns ..= max_ns` at 3
//! significant digits (auto-resize stays off), and a value above `max_ns` is clamped into the
//! top bucket and counted as `saturated`, so the tail is never silently lost and `record` has no
//! error path.
//!
//! Why an interval recorder with a spare histogram: writing an interval log needs a histogram
//! per interval. Swapping the live interval histogram with a pre-allocated spare and resetting it
//! is O(1) and allocation-free, so the loop can roll intervals itself while a slower thread or
//! the end of the run serialises the spare.

use std::fmt::Write as _;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::time::{Duration, SystemTime};

use hdrhistogram::Histogram;
use hdrhistogram::serialization::V2DeflateSerializer;
use hdrhistogram::serialization::interval_log::{IntervalLogWriterBuilder, Tag};

use crate::RtError;

const SIGFIGS: u8 = 3;
const NS_PER_US: f64 = 1_000.0;

/// Percentiles of a latency histogram, in µs.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct Percentiles {
    pub p50: f64,
    pub p90: f64,
    pub p99: f64,
    pub p999: f64,
    pub p9999: f64,
    pub max: f64,
    pub min: f64,
    pub mean: f64,
    pub count: u64,
}

/// A named latency histogram over `0 ..= max_ns` that records without allocating or failing.
#[derive(Debug, Clone)]
pub struct LatencyHistogram {
    name: String,
    max_ns: u64,
    hist: Histogram<u64>,
    saturated: u64,
}

impl LatencyHistogram {
    /// A histogram with 3 significant digits, lowest discernible 1 ns, highest `max_ns`
    /// (at least 2), fully allocated now.
    pub fn new(name: &str, max_ns: u64) -> Result<Self, RtError> {
        let hist = Histogram::new_with_bounds(1, max_ns, SIGFIGS).map_err(|e| {
            RtError::HistogramBounds {
                name: name.to_string(),
                max_ns,
                reason: format!("{e:?}"),
            }
        })?;
        Ok(Self {
            name: name.to_string(),
            max_ns,
            hist,
            saturated: 0,
        })
    }

    /// Record one value. Values above `max_ns` are recorded as `max_ns` and counted in
    /// [`saturated`](Self::saturated). Never allocates, never fails.
    #[inline]
    pub fn record(&mut self, value_ns: u64) {
        let v = if value_ns > self.max_ns {
            self.saturated += 1;
            self.max_ns
        } else {
            value_ns
        };
        // Cannot fail: v is within the bounds allocated at creation.
        if self.hist.record(v).is_err() {
            self.saturated += 1;
        }
    }

    /// The name given at creation.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Highest trackable value.
    pub fn max_ns(&self) -> u64 {
        self.max_ns
    }

    /// Values that were above `max_ns` and clamped to it.
    pub fn saturated(&self) -> u64 {
        self.saturated
    }

    /// Number of values recorded.
    pub fn count(&self) -> u64 {
        self.hist.len()
    }

    /// The underlying HdrHistogram (values in ns).
    pub fn histogram(&self) -> &Histogram<u64> {
        &self.hist
    }

    /// Forget all values (keeps the allocation).
    pub fn reset(&mut self) {
        self.hist.reset();
        self.saturated = 0;
    }

    /// Percentiles in µs; all zero when empty.
    pub fn summary_us(&self) -> Percentiles {
        percentiles_us(&self.hist)
    }

    /// Add `other`'s values (and saturation count). Values above this histogram's `max_ns`
    /// saturate, as in [`record`](Self::record).
    pub fn merge(&mut self, other: &LatencyHistogram) {
        self.saturated += other.saturated;
        if other.max_ns <= self.max_ns && self.hist.add(&other.hist).is_ok() {
            return;
        }
        for v in other.hist.iter_recorded() {
            let value = v.value_iterated_to();
            let n = v.count_at_value();
            let clamped = if value > self.max_ns {
                self.saturated += n;
                self.max_ns
            } else {
                value
            };
            if self.hist.record_n(clamped, n).is_err() {
                self.saturated += n;
            }
        }
    }
}

/// A cumulative histogram plus a per-interval one, both fed by each `record()`.
#[derive(Debug, Clone)]
pub struct IntervalRecorder {
    cumulative: LatencyHistogram,
    interval: LatencyHistogram,
    spare: LatencyHistogram,
}

impl IntervalRecorder {
    /// Three histograms of the same bounds, all allocated now.
    pub fn new(name: &str, max_ns: u64) -> Result<Self, RtError> {
        let cumulative = LatencyHistogram::new(name, max_ns)?;
        Ok(Self {
            interval: cumulative.clone(),
            spare: cumulative.clone(),
            cumulative,
        })
    }

    /// Record into both the cumulative and the current interval histogram. No allocation.
    #[inline]
    pub fn record(&mut self, value_ns: u64) {
        self.cumulative.record(value_ns);
        self.interval.record(value_ns);
    }

    /// End the current interval: return its histogram and start an empty one. O(1), no
    /// allocation; the returned histogram stays valid until the next `take_interval`.
    pub fn take_interval(&mut self) -> &LatencyHistogram {
        std::mem::swap(&mut self.interval, &mut self.spare);
        self.interval.reset();
        &self.spare
    }

    /// Everything recorded so far.
    pub fn cumulative(&self) -> &LatencyHistogram {
        &self.cumulative
    }

    /// The interval in progress.
    pub fn current_interval(&self) -> &LatencyHistogram {
        &self.interval
    }
}

/// Writes an HdrHistogram interval log (`.hlog`, V2 deflate-compressed histograms, ns values),
/// readable by HdrHistogram's `HistogramLogProcessor` and plotters.
pub struct HlogWriter {
    path: PathBuf,
    out: std::io::BufWriter<std::fs::File>,
    serializer: V2DeflateSerializer,
}

impl std::fmt::Debug for HlogWriter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("HlogWriter")
            .field("path", &self.path)
            .finish_non_exhaustive()
    }
}

impl HlogWriter {
    /// Create (truncate) `path` and write the header. Interval start offsets are seconds since
    /// `start_time` (written as both StartTime and BaseTime).
    pub fn new(path: impl AsRef<Path>, start_time: SystemTime) -> Result<Self, RtError> {
        let path = path.as_ref().to_path_buf();
        let io_err = |source| RtError::Io {
            path: path.clone(),
            source,
        };
        let file = std::fs::File::create(&path).map_err(io_err)?;
        let mut out = std::io::BufWriter::new(file);
        let mut serializer = V2DeflateSerializer::new();
        IntervalLogWriterBuilder::new()
            .add_comment("[Logged with telepass rt: latencies in ns]")
            .add_comment("[Histogram log format version 1.3]")
            .with_start_time(start_time)
            .with_base_time(start_time)
            .begin_log_with(&mut out, &mut serializer)
            .map_err(io_err)?;
        out.write_all(
            b"\"StartTimestamp\",\"Interval_Length\",\"Interval_Max\",\"Interval_Compressed_Histogram\"\n",
        )
        .map_err(io_err)?;
        Ok(Self {
            path,
            out,
            serializer,
        })
    }

    /// Append one interval: `hist` covering `duration_s` seconds from `start_offset_s` after the
    /// start time, with an optional tag (no ',', ' ', CR, LF).
    pub fn write_interval(
        &mut self,
        hist: &LatencyHistogram,
        start_offset_s: f64,
        duration_s: f64,
        tag: Option<&str>,
    ) -> Result<(), RtError> {
        let secs = |what, value_s: f64| {
            Duration::try_from_secs_f64(value_s)
                .map_err(|_| RtError::InvalidIntervalTime { what, value_s })
        };
        let start = secs("start_offset_s", start_offset_s)?;
        let duration = secs("duration_s", duration_s)?;
        let tag = match tag {
            Some(t) => Some(Tag::new(t).ok_or_else(|| RtError::InvalidTag(t.to_string()))?),
            None => None,
        };
        // A header-less builder writes nothing: it only lends a writer for this interval, so we
        // need not keep the borrowing IntervalLogWriter alive in the struct.
        let mut writer = IntervalLogWriterBuilder::new()
            .begin_log_with(&mut self.out, &mut self.serializer)
            .map_err(|source| RtError::Io {
                path: self.path.clone(),
                source,
            })?;
        writer
            .write_histogram(hist.histogram(), start, duration, tag)
            .map_err(|e| RtError::Hlog {
                path: self.path.clone(),
                reason: e.to_string(),
            })
    }

    /// Flush buffered intervals to the file.
    pub fn flush(&mut self) -> Result<(), RtError> {
        self.out.flush().map_err(|source| RtError::Io {
            path: self.path.clone(),
            source,
        })
    }
}

/// A percentile table in µs: name, count, p50, p90, p99, p99.9, p99.99, max.
pub fn render_table(rows: &[(&str, &Percentiles)]) -> String {
    let name_w = rows
        .iter()
        .map(|(n, _)| n.chars().count())
        .max()
        .unwrap_or(0)
        .max(4);
    let mut out = String::new();
    let _ = writeln!(
        out,
        "{:<name_w$} {:>10} {:>10} {:>10} {:>10} {:>10} {:>10} {:>10}",
        "name", "count", "p50 µs", "p90 µs", "p99 µs", "p99.9 µs", "p99.99 µs", "max µs"
    );
    for (name, p) in rows {
        let _ = writeln!(
            out,
            "{name:<name_w$} {:>10} {:>10.3} {:>10.3} {:>10.3} {:>10.3} {:>10.3} {:>10.3}",
            p.count, p.p50, p.p90, p.p99, p.p999, p.p9999, p.max
        );
    }
    out
}

/// Percentiles in µs of a bare histogram of nanoseconds; all zero when
/// empty (what [`LatencyHistogram::summary_us`] reports).
pub fn percentiles_us(h: &Histogram<u64>) -> Percentiles {
    let q = |quantile: f64| h.value_at_quantile(quantile) as f64 / NS_PER_US;
    Percentiles {
        p50: q(0.5),
        p90: q(0.9),
        p99: q(0.99),
        p999: q(0.999),
        p9999: q(0.9999),
        max: h.max() as f64 / NS_PER_US,
        min: h.min() as f64 / NS_PER_US,
        mean: h.mean() / NS_PER_US,
        count: h.len(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use hdrhistogram::serialization::Deserializer;
    use hdrhistogram::serialization::interval_log::{IntervalLogIterator, LogEntry};

    fn close(a: f64, b: f64) -> bool {
        // 3 significant digits: relative error below 0.1 %.
        (a - b).abs() <= b.abs() * 1e-3 + 1e-9
    }

    #[test]
    fn percentiles_of_known_data() {
        let mut h = LatencyHistogram::new("t", 10_000_000).unwrap();
        // 1..=10000 µs, each once.
        for us in 1..=10_000u64 {
            h.record(us * 1_000);
        }
        let p = h.summary_us();
        assert_eq!(p.count, 10_000);
        assert!(close(p.p50, 5_000.0), "{p:?}");
        assert!(close(p.p90, 9_000.0), "{p:?}");
        assert!(close(p.p99, 9_900.0), "{p:?}");
        assert!(close(p.p999, 9_990.0), "{p:?}");
        assert!(close(p.p9999, 9_999.0), "{p:?}");
        assert!(close(p.max, 10_000.0), "{p:?}");
        assert!(close(p.min, 1.0), "{p:?}");
        assert!(close(p.mean, 5_000.5), "{p:?}");
        assert_eq!(h.saturated(), 0);
    }

    #[test]
    fn empty_summary_is_zero() {
        let h = LatencyHistogram::new("t", 1_000).unwrap();
        assert_eq!(h.summary_us(), Percentiles::default());
    }

    #[test]
    fn saturation_clamps_and_counts() {
        let mut h = LatencyHistogram::new("t", 1_000_000).unwrap();
        h.record(500);
        h.record(2_000_000);
        h.record(u64::MAX);
        h.record(0);
        assert_eq!(h.count(), 4);
        assert_eq!(h.saturated(), 2);
        let p = h.summary_us();
        assert!(close(p.max, 1_000.0), "{p:?}");
        assert_eq!(p.min, 0.0);
    }

    #[test]
    fn invalid_bounds_are_an_error() {
        assert!(matches!(
            LatencyHistogram::new("bad", 1),
            Err(RtError::HistogramBounds { .. })
        ));
    }

    #[test]
    fn merge_adds_counts_and_saturation() {
        let mut a = LatencyHistogram::new("a", 1_000_000).unwrap();
        let mut b = LatencyHistogram::new("b", 1_000_000).unwrap();
        a.record(1_000);
        b.record(2_000);
        b.record(5_000_000);
        a.merge(&b);
        assert_eq!(a.count(), 3);
        assert_eq!(a.saturated(), 1);
        // A wider histogram merged into a narrower one saturates its tail.
        let mut wide = LatencyHistogram::new("w", 100_000_000).unwrap();
        wide.record(50_000_000);
        wide.record(10);
        a.merge(&wide);
        assert_eq!(a.count(), 5);
        assert_eq!(a.saturated(), 2);
        assert!(close(a.summary_us().max, 1_000.0));
    }

    #[test]
    fn interval_recorder_swaps_and_resets() {
        let mut r = IntervalRecorder::new("r", 1_000_000).unwrap();
        for v in [10, 20, 30] {
            r.record(v);
        }
        assert_eq!(r.take_interval().count(), 3);
        assert_eq!(r.current_interval().count(), 0);
        r.record(40);
        let second = r.take_interval();
        assert_eq!(second.count(), 1);
        assert_eq!(second.histogram().max(), 40);
        assert_eq!(r.cumulative().count(), 4);
    }

    #[test]
    fn hlog_roundtrip_three_intervals() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("rt.hlog");
        let start = SystemTime::UNIX_EPOCH + Duration::from_secs(1_700_000_000);
        let mut rec = IntervalRecorder::new("lat", 10_000_000).unwrap();
        let mut w = HlogWriter::new(&path, start).unwrap();
        let counts = [5u64, 17, 100];
        for (i, &n) in counts.iter().enumerate() {
            for v in 0..n {
                rec.record(1_000 + v * 10);
            }
            w.write_interval(rec.take_interval(), i as f64, 1.0, Some("master"))
                .unwrap();
        }
        assert!(matches!(
            w.write_interval(rec.take_interval(), 3.0, 1.0, Some("bad tag")),
            Err(RtError::InvalidTag(_))
        ));
        assert!(matches!(
            w.write_interval(rec.take_interval(), -1.0, 1.0, None),
            Err(RtError::InvalidIntervalTime { .. })
        ));
        w.flush().unwrap();
        drop(w);

        let bytes = std::fs::read(&path).unwrap();
        let text = String::from_utf8(bytes.clone()).unwrap();
        assert!(text.contains("#[Histogram log format version 1.3]"));
        let mut deser = Deserializer::new();
        let mut got = Vec::new();
        let mut base_time = None;
        for entry in IntervalLogIterator::new(&bytes) {
            match entry.unwrap() {
                LogEntry::BaseTime(t) => base_time = Some(t),
                LogEntry::StartTime(_) => {}
                LogEntry::Interval(ilh) => {
                    let b64 = ilh.encoded_histogram();
                    let raw = decode_base64(b64);
                    let h: Histogram<u64> = deser.deserialize(&mut raw.as_slice()).unwrap();
                    assert_eq!(ilh.tag().map(|t| t.as_str()), Some("master"));
                    got.push((ilh.start_timestamp().as_secs_f64(), h.len()));
                }
            }
        }
        assert_eq!(base_time, Some(Duration::from_secs(1_700_000_000)));
        assert_eq!(got, vec![(0.0, 5), (1.0, 17), (2.0, 100)]);
        let _ = std::fs::remove_file(&path);
    }

    /// Minimal standard base64 decoder (the test must not pull a dependency for it).
    fn decode_base64(s: &str) -> Vec<u8> {
        let val = |c: u8| match c {
            b'A'..=b'Z' => c - b'A',
            b'a'..=b'z' => c - b'a' + 26,
            b'0'..=b'9' => c - b'0' + 52,
            b'+' => 62,
            b'/' => 63,
            _ => panic!("bad base64 {c}"),
        };
        let mut out = Vec::new();
        let bytes: Vec<u8> = s.bytes().filter(|&c| c != b'=').collect();
        for chunk in bytes.chunks(4) {
            let mut acc = 0u32;
            for (i, &c) in chunk.iter().enumerate() {
                acc |= u32::from(val(c)) << (18 - 6 * i);
            }
            let n = chunk.len() * 6 / 8;
            for i in 0..n {
                out.push((acc >> (16 - 8 * i)) as u8);
            }
        }
        out
    }

    #[test]
    fn table_has_all_columns_and_rows() {
        let mut h = LatencyHistogram::new("x", 1_000_000).unwrap();
        h.record(12_345);
        let p = h.summary_us();
        let t = render_table(&[("master wake", &p), ("slave", &Percentiles::default())]);
        let lines: Vec<&str> = t.lines().collect();
        assert_eq!(lines.len(), 3);
        for col in [
            "name", "count", "p50", "p90", "p99", "p99.9", "p99.99", "max",
        ] {
            assert!(lines[0].contains(col), "{col}");
        }
        assert!(lines[1].starts_with("master wake"));
        assert!(lines[1].contains(&format!("{:.3}", p.p50)), "{}", lines[1]);
        assert!(lines[1].contains(" 1 "), "{}", lines[1]);
        assert!(lines[2].starts_with("slave"));
    }
}
