//! Telemetry rows to and from CSV.
//!
//! The header is the row struct's field names in declaration order, and
//! floats are written in their shortest round-tripping form (the `csv`
//! serializer uses `ryu`), so a CSV read back equals the rows written.

use std::path::Path;

use serde::Deserialize;
use teleop::{MasterRow, SlaveRow};

use crate::ReportError;
pub use results::csv::{CsvSink, ReadRows, csv_header};

fn write_rows<R: serde::Serialize + Default>(path: &Path, rows: &[R]) -> Result<(), ReportError> {
    Ok(results::csv::write_rows(path, rows)?)
}

pub fn write_master_csv(path: impl AsRef<Path>, rows: &[MasterRow]) -> Result<(), ReportError> {
    write_rows(path.as_ref(), rows)
}

pub fn write_slave_csv(path: impl AsRef<Path>, rows: &[SlaveRow]) -> Result<(), ReportError> {
    write_rows(path.as_ref(), rows)
}

/// Master rows back from a CSV; a torn last line (a killed writer) is
/// dropped and reported in [`ReadRows::torn_last_line`].
pub fn read_master_rows(path: impl AsRef<Path>) -> Result<ReadRows<MasterRow>, ReportError> {
    Ok(results::csv::read_rows::<MasterRowDe, _>(path.as_ref())?)
}

/// Slave rows back from a CSV (see [`read_master_rows`]).
pub fn read_slave_rows(path: impl AsRef<Path>) -> Result<ReadRows<SlaveRow>, ReportError> {
    Ok(results::csv::read_rows::<SlaveRowDe, _>(path.as_ref())?)
}

pub fn read_master_csv(path: impl AsRef<Path>) -> Result<Vec<MasterRow>, ReportError> {
    read_master_rows(path).map(|r| r.rows)
}

pub fn read_slave_csv(path: impl AsRef<Path>) -> Result<Vec<SlaveRow>, ReportError> {
    read_slave_rows(path).map(|r| r.rows)
}

// The telemetry rows derive only `Serialize`, so reading goes through
// mirrors. The exhaustive struct literals in the `From` impls make a field
// added to the schema a compile error here rather than a silent zero.
macro_rules! mirror {
    ($de:ident => $row:ident { $($field:ident: $ty:ty),* $(,)? }) => {
        #[derive(Deserialize)]
        struct $de { $($field: $ty),* }

        impl From<$de> for $row {
            fn from(d: $de) -> Self {
                $row { $($field: d.$field),* }
            }
        }
    };
}

mirror!(MasterRowDe => MasterRow {
    t_s: f64,
    x_hd_rad: f64,
    x_m_rad: f64,
    v_m_rad_s: f64,
    f_h_nm: f64,
    f_mc: f64,
    po_m: f64,
    f_pc: f64,
    f_fb: f64,
    motor_torque_nm: f64,
    pc_active: u8,
    watchdog: u8,
    feedback_age_s: f64,
});

mirror!(SlaveRowDe => SlaveRow {
    t_s: f64,
    x_d_rad: f64,
    v_sc_rad_s: f64,
    f_s: f64,
    po_s: f64,
    v_pc: f64,
    v_cmd_rad_s: f64,
    x_sc_rad: f64,
    x_sc_without_pc_rad: f64,
    x_a_rad: f64,
    wheel_force_lbf: f64,
    vehicle_speed_m_s: f64,
    pc_active: u8,
    watchdog: u8,
    command_age_s: f64,
});

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_util::TempDir;

    fn master_rows() -> Vec<MasterRow> {
        (0..50)
            .map(|i| {
                let t = f64::from(i) * 1e-3;
                MasterRow {
                    t_s: t,
                    x_hd_rad: (t * 0.1).sin() / 3.0,
                    x_m_rad: 0.1 + t / 7.0,
                    v_m_rad_s: -1.0 / 3.0 * t,
                    f_h_nm: 1e-300 * f64::from(i),
                    f_mc: f64::from(i) * std::f64::consts::PI,
                    po_m: -0.000_123_456_789_012_345_6,
                    f_pc: 1.0e17 + f64::from(i),
                    f_fb: f64::MIN_POSITIVE,
                    motor_torque_nm: 2.5,
                    pc_active: u8::from(i % 2 == 0),
                    watchdog: u8::from(i > 40),
                    feedback_age_s: -1.0,
                }
            })
            .collect()
    }

    fn slave_rows() -> Vec<SlaveRow> {
        (0..20)
            .map(|i| {
                let t = f64::from(i) * 0.2;
                SlaveRow {
                    t_s: t,
                    x_d_rad: t.cos() / 9.0,
                    v_sc_rad_s: 0.3,
                    f_s: -7.0 / 11.0,
                    po_s: f64::EPSILON,
                    v_pc: -t,
                    v_cmd_rad_s: t * 0.7,
                    x_sc_rad: t / 13.0,
                    x_sc_without_pc_rad: t / 17.0,
                    x_a_rad: 0.1 + 0.2,
                    wheel_force_lbf: 12.345_678_901_234_5,
                    vehicle_speed_m_s: 0.2,
                    pc_active: 1,
                    watchdog: 0,
                    command_age_s: 0.123,
                }
            })
            .collect()
    }

    #[test]
    fn master_round_trip_is_exact() {
        let dir = TempDir::new("csv-m");
        let path = dir.path().join("master.csv");
        let rows = master_rows();
        write_master_csv(&path, &rows).unwrap();
        assert_eq!(read_master_csv(&path).unwrap(), rows);
    }

    #[test]
    fn slave_round_trip_is_exact() {
        let dir = TempDir::new("csv-s");
        let path = dir.path().join("slave.csv");
        let rows = slave_rows();
        write_slave_csv(&path, &rows).unwrap();
        assert_eq!(read_slave_csv(&path).unwrap(), rows);
    }

    #[test]
    fn non_finite_values_round_trip() {
        let dir = TempDir::new("csv-nan");
        let path = dir.path().join("slave.csv");
        let row = SlaveRow {
            po_s: f64::INFINITY,
            v_pc: f64::NEG_INFINITY,
            f_s: f64::NAN,
            ..SlaveRow::default()
        };
        write_slave_csv(&path, &[row]).unwrap();
        let back = read_slave_csv(&path).unwrap();
        assert_eq!(back[0].po_s, f64::INFINITY);
        assert_eq!(back[0].v_pc, f64::NEG_INFINITY);
        assert!(back[0].f_s.is_nan());
    }

    #[test]
    fn headers_are_the_field_names_in_order() {
        let dir = TempDir::new("csv-h");
        let m = dir.path().join("m.csv");
        let s = dir.path().join("s.csv");
        // Zero rows: the header must still be there.
        write_master_csv(&m, &[]).unwrap();
        write_slave_csv(&s, &slave_rows()).unwrap();
        let m_text = std::fs::read_to_string(&m).unwrap();
        let s_text = std::fs::read_to_string(&s).unwrap();
        assert_eq!(
            m_text,
            "t_s,x_hd_rad,x_m_rad,v_m_rad_s,f_h_nm,f_mc,po_m,f_pc,f_fb,\
             motor_torque_nm,pc_active,watchdog,feedback_age_s\n"
        );
        assert_eq!(
            s_text.lines().next().unwrap(),
            "t_s,x_d_rad,v_sc_rad_s,f_s,po_s,v_pc,v_cmd_rad_s,x_sc_rad,x_sc_without_pc_rad,\
             x_a_rad,wheel_force_lbf,vehicle_speed_m_s,pc_active,watchdog,command_age_s"
        );
        assert_eq!(s_text.lines().count(), 1 + slave_rows().len());
    }

    #[test]
    fn sink_counts_rows_and_reports_missing_directory() {
        let dir = TempDir::new("csv-sink");
        let path = dir.path().join("m.csv");
        let mut sink = CsvSink::<MasterRow>::open(&path).unwrap();
        for row in master_rows().iter().take(7) {
            sink.push(row).unwrap();
        }
        assert_eq!(sink.finish().unwrap(), 7);
        assert_eq!(read_master_csv(&path).unwrap().len(), 7);

        let missing = dir.path().join("no-such-dir").join("m.csv");
        let err = CsvSink::<MasterRow>::open(&missing).unwrap_err();
        assert!(err.to_string().contains("no-such-dir"), "{err}");
    }

    #[test]
    fn reading_a_file_with_a_missing_column_fails_naming_it() {
        let dir = TempDir::new("csv-bad");
        let path = dir.path().join("s.csv");
        std::fs::write(&path, "t_s,x_d_rad\n0,0\n").unwrap();
        let err = read_slave_csv(&path).unwrap_err();
        assert!(matches!(err, ReportError::Results(_)));
        assert!(err.to_string().contains("s.csv"), "{err}");
    }
}
