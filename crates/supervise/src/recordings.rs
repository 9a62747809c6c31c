//! A run's recording: every process of every mode records into its own
//! `<role>-<incarnation>.mcap` beside its other files (a restarted process
//! starts a file of its own, a killed one leaves what reached the disk);
//! after the run they become the one file the user asked for.

use std::path::{Path, PathBuf};

use recording::{MergeReport, merge};

use crate::SuperviseError;

/// The per-process recordings in `dirs`, in a stable order (per folder:
/// by file name, so roles then incarnations).
pub fn process_recordings(dirs: &[PathBuf]) -> Vec<PathBuf> {
    let mut all = Vec::new();
    for d in dirs {
        let mut here: Vec<PathBuf> = std::fs::read_dir(d)
            .map(|it| {
                it.filter_map(|e| e.ok().map(|e| e.path()))
                    .filter(|p| p.extension().is_some_and(|x| x == "mcap"))
                    .collect()
            })
            .unwrap_or_default();
        here.sort();
        all.extend(here);
    }
    all
}

/// Merges the processes' recordings in `dirs` into `out` and removes them
/// (they are copies of what `out` now holds); on failure they stay.
pub fn merge_run_recordings(dirs: &[PathBuf], out: &Path) -> Result<MergeReport, SuperviseError> {
    let inputs = process_recordings(dirs);
    if inputs.is_empty() {
        return Err(SuperviseError::NothingRecorded {
            out: out.to_path_buf(),
        });
    }
    let report = merge(&inputs, out)?;
    for p in &inputs {
        let _ = std::fs::remove_file(p);
    }
    Ok(report)
}
