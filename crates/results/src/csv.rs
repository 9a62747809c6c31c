//! Telemetry rows to and from CSV: the header is the row struct's field
//! names in declaration order, and floats are written in their shortest
//! round-tripping form (the `csv` serializer uses `ryu`), so a CSV read back
//! equals the rows written.
//!
//! Files are appended while a run goes, so a process killed mid-write can
//! leave a last line without its newline: [`read_rows`] drops such a line
//! (and says so) rather than failing on it.

use std::fs::File;
use std::io::{BufWriter, Read};
use std::marker::PhantomData;
use std::path::{Path, PathBuf};

use serde::{Serialize, de::DeserializeOwned};

use crate::ResultsError;

/// The CSV header of row type `R`: its serialized field names in order.
///
/// Taken from a default row, so it is known before the first real row and a
/// file always starts with its header, even when a run dies early.
pub fn csv_header<R: Serialize + Default>() -> Result<Vec<String>, csv::Error> {
    let mut wtr = csv::Writer::from_writer(Vec::new());
    wtr.serialize(R::default())?;
    let bytes = wtr.into_inner().map_err(|e| e.into_error())?;
    let mut rdr = csv::Reader::from_reader(bytes.as_slice());
    Ok(rdr.headers()?.iter().map(str::to_owned).collect())
}

/// A streaming CSV writer: the header goes out on `open`, each `push`
/// appends one row to a buffered file, `flush` hands the buffer to the OS.
pub struct CsvSink<R> {
    path: PathBuf,
    wtr: csv::Writer<BufWriter<File>>,
    rows: u64,
    _row: PhantomData<fn(&R)>,
}

impl<R> std::fmt::Debug for CsvSink<R> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CsvSink")
            .field("path", &self.path)
            .field("rows", &self.rows)
            .finish()
    }
}

impl<R: Serialize + Default> CsvSink<R> {
    pub fn open(path: impl AsRef<Path>) -> Result<Self, ResultsError> {
        let path = path.as_ref().to_path_buf();
        let csv_err = |source| ResultsError::Csv {
            path: path.clone(),
            source,
        };
        let header = csv_header::<R>().map_err(csv_err)?;
        let file = File::create(&path).map_err(|e| ResultsError::io(&path, e))?;
        // The header is written by hand so that it is present with zero rows;
        // rows are then serialized without the writer's own header logic.
        let mut wtr = csv::WriterBuilder::new()
            .has_headers(false)
            .from_writer(BufWriter::with_capacity(64 * 1024, file));
        wtr.write_record(&header).map_err(csv_err)?;
        Ok(Self {
            path,
            wtr,
            rows: 0,
            _row: PhantomData,
        })
    }

    pub fn push(&mut self, row: &R) -> Result<(), ResultsError> {
        self.wtr
            .serialize(row)
            .map_err(|source| ResultsError::Csv {
                path: self.path.clone(),
                source,
            })?;
        self.rows += 1;
        Ok(())
    }

    /// Hands the buffered rows to the OS (a crash of the process then loses none of them).
    pub fn flush(&mut self) -> Result<(), ResultsError> {
        self.wtr
            .flush()
            .map_err(|e| ResultsError::io(&self.path, e))
    }

    /// Rows pushed so far.
    pub fn rows(&self) -> u64 {
        self.rows
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Flush and close; returns the number of rows written.
    pub fn finish(mut self) -> Result<u64, ResultsError> {
        self.flush()?;
        Ok(self.rows)
    }
}

/// Writes `rows` to a new CSV at `path`.
pub fn write_rows<R: Serialize + Default>(path: &Path, rows: &[R]) -> Result<(), ResultsError> {
    let mut sink = CsvSink::<R>::open(path)?;
    for row in rows {
        sink.push(row)?;
    }
    sink.finish().map(drop)
}

/// Rows read back, and whether a torn last line (no newline) was dropped.
#[derive(Debug, Clone, PartialEq)]
pub struct ReadRows<R> {
    pub rows: Vec<R>,
    pub torn_last_line: bool,
}

/// Reads a CSV written by [`CsvSink`], as `D` converted into `R`. A last
/// line without its newline (the writer was killed mid-line) is dropped.
pub fn read_rows<D, R>(path: &Path) -> Result<ReadRows<R>, ResultsError>
where
    D: DeserializeOwned + Into<R>,
{
    let mut bytes = Vec::new();
    File::open(path)
        .and_then(|mut f| f.read_to_end(&mut bytes))
        .map_err(|e| ResultsError::io(path, e))?;
    let torn = !bytes.is_empty() && !bytes.ends_with(b"\n");
    if torn {
        let keep = bytes.iter().rposition(|b| *b == b'\n').map_or(0, |i| i + 1);
        bytes.truncate(keep);
    }
    let csv_err = |source| ResultsError::Csv {
        path: path.to_path_buf(),
        source,
    };
    let mut rdr = csv::Reader::from_reader(bytes.as_slice());
    let rows = rdr
        .deserialize::<D>()
        .map(|row| row.map(Into::into).map_err(csv_err))
        .collect::<Result<Vec<R>, _>>()?;
    Ok(ReadRows {
        rows,
        torn_last_line: torn,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde::Deserialize;

    #[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
    struct Row {
        t_s: f64,
        n: u8,
    }

    #[test]
    fn round_trips_and_drops_a_torn_last_line() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().to_path_buf();
        let path = dir.join("rows.csv");
        let rows = [Row { t_s: 0.1, n: 1 }, Row { t_s: 0.2, n: 0 }];
        write_rows(&path, &rows).unwrap();
        let back = read_rows::<Row, Row>(&path).unwrap();
        assert_eq!(back.rows, rows);
        assert!(!back.torn_last_line);
        // A killed writer: half a row at the end.
        let mut text = std::fs::read_to_string(&path).unwrap();
        text.push_str("0.30000");
        std::fs::write(&path, text).unwrap();
        let back = read_rows::<Row, Row>(&path).unwrap();
        assert_eq!(back.rows, rows);
        assert!(back.torn_last_line);
        assert_eq!(csv_header::<Row>().unwrap(), ["t_s", "n"]);
    }
}
