//! Telemetry CSV, report JSON, metric tables and plots.
//!
//! Everything here is off the real-time path: the loops hand rows to a
//! [`CsvSink`] (buffered, no per-row allocation beyond the writer's buffer)
//! and the rest runs after a run has ended.

pub mod csv_out;
pub mod error;
pub mod output_dir;
pub mod plots;
pub mod summary;
pub mod table;

pub use csv_out::{
    CsvSink, ReadRows, csv_header, read_master_csv, read_master_rows, read_slave_csv,
    read_slave_rows, write_master_csv, write_slave_csv,
};
pub use error::ReportError;
pub use output_dir::OutputDir;
pub use plots::{
    RunRows, ScenarioPlots, fonts_available, plot_comparison, plot_heatmap,
    plot_heatmap_with_marks, plot_run,
};

pub use summary::{
    ChannelEnergy, Report, RunSummary, VehicleSummary, read_report_json, write_report_json,
};
pub use table::{render_metrics_table, render_named_table};

#[cfg(test)]
pub(crate) mod test_util;
