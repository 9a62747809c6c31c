//! Where rows go: a telemetry ring drained into a CSV, and the interval
//! statistics of the rows' probe columns (for the live monitor).

use std::path::PathBuf;

use serde::Serialize;
use teleop::Probes;

use crate::RecordError;
use crate::csv::CsvSink;
use crate::ring::Consumer;

/// One probe column over an interval: its name and last, smallest and
/// largest value (NaN when no row came).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProbeStat {
    pub name: &'static str,
    pub last: f64,
    pub min: f64,
    pub max: f64,
}

impl ProbeStat {
    pub fn empty(name: &'static str) -> Self {
        Self {
            name,
            last: f64::NAN,
            min: f64::NAN,
            max: f64::NAN,
        }
    }

    fn add(&mut self, v: f64) {
        self.last = v;
        // NaN-aware: the first value replaces the NaN start.
        self.min = if self.min.is_nan() {
            v
        } else {
            self.min.min(v)
        };
        self.max = if self.max.is_nan() {
            v
        } else {
            self.max.max(v)
        };
    }
}

/// Something the writer drains periodically.
pub trait RowDrain: Send {
    /// Moves every row waiting in the ring to the file; returns how many.
    fn drain(&mut self) -> Result<u64, RecordError>;
    /// Rows written, rows the loop dropped (ring full).
    fn counts(&self) -> (u64, u64);
    fn capacity(&self) -> u64;
    /// The probe columns since the last call (then reset).
    fn take_probes(&mut self) -> [ProbeStat; 4];
    /// Every row drained since the last call, as JSON (for a recording);
    /// `None` when not recording.
    fn take_json(&mut self, out: &mut Vec<(f64, serde_json::Value)>) {
        let _ = out;
    }
}

/// A telemetry ring drained into a CSV file.
#[derive(Debug)]
pub struct CsvRows<R: Copy + Serialize + Default + Send + Probes> {
    ring: Consumer<R>,
    sink: CsvSink<R>,
    probes: [ProbeStat; 4],
    /// Rows kept for a recording between two `take_json` calls.
    keep: Option<Vec<R>>,
}

impl<R: Copy + Serialize + Default + Send + Probes> CsvRows<R> {
    /// Creates the CSV (header written now).
    pub fn open(ring: Consumer<R>, path: PathBuf) -> Result<Self, RecordError> {
        Ok(Self {
            ring,
            sink: CsvSink::open(path)?,
            probes: R::PROBES.map(ProbeStat::empty),
            keep: None,
        })
    }

    /// Also hands every row to a recording (`take_json`).
    pub fn recording(mut self) -> Self {
        self.keep = Some(Vec::with_capacity(1024));
        self
    }
}

impl<R: Copy + Serialize + Default + Send + Probes> RowDrain for CsvRows<R> {
    fn drain(&mut self) -> Result<u64, RecordError> {
        let mut err = None;
        let (sink, probes, keep) = (&mut self.sink, &mut self.probes, &mut self.keep);
        let n = self.ring.drain(|r| {
            for (p, v) in probes.iter_mut().zip(r.probe_values()) {
                p.add(v);
            }
            if let Some(k) = keep.as_mut() {
                k.push(*r);
            }
            if err.is_none()
                && let Err(e) = sink.push(r)
            {
                err = Some(e);
            }
        });
        match err {
            Some(e) => Err(e),
            None => {
                sink.flush()?;
                Ok(n as u64)
            }
        }
    }

    fn counts(&self) -> (u64, u64) {
        (self.sink.rows(), self.ring.dropped())
    }

    fn capacity(&self) -> u64 {
        self.ring.capacity() as u64
    }

    fn take_probes(&mut self) -> [ProbeStat; 4] {
        std::mem::replace(&mut self.probes, R::PROBES.map(ProbeStat::empty))
    }

    fn take_json(&mut self, out: &mut Vec<(f64, serde_json::Value)>) {
        if let Some(k) = self.keep.as_mut() {
            for r in k.drain(..) {
                let v = serde_json::to_value(r).unwrap_or_default();
                let t = v
                    .get("t_s")
                    .and_then(serde_json::Value::as_f64)
                    .unwrap_or(0.0);
                out.push((t, v));
            }
        }
    }
}
