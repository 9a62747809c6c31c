//! End of a process's run: rows CSV, `.hlog` and the result JSON, all off
//! the real-time path.

use std::time::SystemTime;

use rt::LatencyHistogram;

use crate::result::{ProcessResult, result_path, write_result};
use crate::seqfile::{SeqFile, write_seq_file};
use crate::{ProcessOpts, RuntimeError, common};

/// Writes `<role>-<inc>.csv` (when `rows` is given and rows are kept),
/// `<role>-<inc>.seq.json`, `<role>-<inc>.hlog` (one whole-run interval per
/// histogram, unless the live writer already filled it with intervals) and
/// `<role>-<inc>.json`, filling the result's row fields.
pub(crate) fn write_all<R: serde::Serialize + Default>(
    opts: &ProcessOpts,
    result: &mut ProcessResult,
    wall_start: SystemTime,
    rows: Option<Vec<R>>,
    hists: &[&LatencyHistogram],
    seqs: &SeqFile,
) -> Result<(), RuntimeError> {
    let dir = &opts.result_dir;
    let (role, inc) = (result.role.clone(), opts.incarnation);
    if let Some(rows) = rows.filter(|_| opts.write_rows) {
        let path = result_path(dir, &role, inc, "csv");
        common::write_rows(&path, &rows)?;
        result.rows = rows.len() as u64;
        result.rows_file = path.file_name().map(|n| n.to_string_lossy().into_owned());
    }
    write_seq_file(&result_path(dir, &role, inc, "seq.json"), seqs)?;
    if seqs.live.is_none() {
        let run_s = (result.last_step_t_s - result.joined_at_s).max(0.0);
        common::write_hlog(
            &result_path(dir, &role, inc, "hlog"),
            wall_start,
            run_s,
            hists,
        )?;
    }
    write_result(&result_path(dir, &role, inc, "json"), result)
}
