//! Where a process's files go and how JSON is written so a reader never
//! sees half a file.

use std::path::{Path, PathBuf};

use protocol::Role;
use serde::{Serialize, de::DeserializeOwned};

use crate::ResultsError;

/// `<dir>/<role>-<incarnation>.<ext>`.
pub fn result_path(dir: &Path, role: Role, incarnation: u32, ext: &str) -> PathBuf {
    dir.join(format!("{}-{incarnation}.{ext}", role.name()))
}

/// `<dir>/<role>-snapshot.json`: the newest live snapshot of a role.
pub fn snapshot_path(dir: &Path, role: Role) -> PathBuf {
    dir.join(format!("{}-snapshot.json", role.name()))
}

/// Writes `v` as pretty JSON through a temporary file and a rename.
pub fn write_json_atomic<T: Serialize + ?Sized>(path: &Path, v: &T) -> Result<(), ResultsError> {
    let text = serde_json::to_string_pretty(v).map_err(|source| ResultsError::Json {
        path: path.to_path_buf(),
        source,
    })?;
    let tmp = path.with_extension("json.tmp");
    std::fs::write(&tmp, text + "\n").map_err(|e| ResultsError::io(&tmp, e))?;
    std::fs::rename(&tmp, path).map_err(|e| ResultsError::io(path, e))
}

pub fn read_json<T: DeserializeOwned>(path: &Path) -> Result<T, ResultsError> {
    let text = std::fs::read_to_string(path).map_err(|e| ResultsError::io(path, e))?;
    serde_json::from_str(&text).map_err(|source| ResultsError::Json {
        path: path.to_path_buf(),
        source,
    })
}
