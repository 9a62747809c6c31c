//! Where rows go: a telemetry ring drained into a CSV (and a recording, if
//! any), and the interval statistics of the rows' probe columns (for the
//! live monitor).

use std::path::PathBuf;

use serde::Serialize;
use teleop::Probes;

use crate::RuntimeError;
use recording::Recorder;

use super::frames::Frames;
use results::csv::CsvSink;
use telemetry::ring::Consumer;
use telemetry::tap::StepRow;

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
    /// Moves every row waiting in the ring to the file (and to `rec`, the
    /// recording, and `live`, the live frames, if any); returns how many.
    fn drain(
        &mut self,
        rec: Option<&mut Recorder>,
        live: Option<&mut Frames>,
    ) -> Result<u64, RuntimeError>;
    /// Rows written, rows the loop dropped (ring full).
    fn counts(&self) -> (u64, u64);
    fn capacity(&self) -> u64;
    /// The probe columns since the last call (then reset).
    fn take_probes(&mut self) -> [ProbeStat; 4];
}

/// A telemetry ring drained into a CSV file.
#[derive(Debug)]
pub struct CsvRows<R: Copy + Serialize + Default + Send + Probes> {
    ring: Consumer<StepRow<R>>,
    sink: CsvSink<R>,
    probes: [ProbeStat; 4],
}

impl<R: Copy + Serialize + Default + Send + Probes> CsvRows<R> {
    /// Creates the CSV (header written now).
    pub fn open(ring: Consumer<StepRow<R>>, path: PathBuf) -> Result<Self, RuntimeError> {
        Ok(Self {
            ring,
            sink: CsvSink::open(path)?,
            probes: R::PROBES.map(ProbeStat::empty),
        })
    }
}

impl<R: Copy + Serialize + Default + Send + Probes> RowDrain for CsvRows<R> {
    fn drain(
        &mut self,
        mut rec: Option<&mut Recorder>,
        mut live: Option<&mut Frames>,
    ) -> Result<u64, RuntimeError> {
        let mut err = None;
        let (sink, probes) = (&mut self.sink, &mut self.probes);
        let n = self.ring.drain(|s| {
            for (p, v) in probes.iter_mut().zip(s.row.probe_values()) {
                p.add(v);
            }
            Frames::row(
                live.as_deref_mut(),
                rec.as_deref_mut(),
                s.wake_ns,
                s.index,
                &s.row,
            );
            if err.is_none()
                && let Err(e) = sink.push(&s.row)
            {
                err = Some(e);
            }
        });
        match err {
            Some(e) => Err(e.into()),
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
}
