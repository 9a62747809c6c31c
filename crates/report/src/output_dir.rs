//! An output folder that is only ever seen complete.
//!
//! Everything is written into a sibling `<final>.partial-<pid>`; [`OutputDir::finish`]
//! renames it to `<final>` in one step. An existing `<final>` is replaced
//! only at that moment (moved aside to `<final>.old-<pid>`, then deleted), so
//! a reader sees either the previous complete folder or the new complete one.
//! A run that is interrupted or dropped without `finish` leaves only the
//! `.partial-<pid>` folder, kept on purpose for a post-mortem: its telemetry
//! is what shows why the run failed. Use [`OutputDir::discard`] to remove it.
//! Stale partial folders of dead runs are never removed automatically.

use std::path::{Path, PathBuf};

use crate::ReportError;

#[derive(Debug)]
pub struct OutputDir {
    final_dir: PathBuf,
    partial_dir: PathBuf,
}

fn sibling(dir: &Path, suffix: &str) -> Result<PathBuf, ReportError> {
    let name = dir
        .file_name()
        .ok_or_else(|| ReportError::invalid(dir, "output folder needs a final name component"))?;
    let mut name = name.to_os_string();
    name.push(suffix);
    Ok(dir.with_file_name(name))
}

impl OutputDir {
    /// Start a fresh `<final_dir>.partial-<pid>` (an old one of this pid is
    /// cleared). `final_dir` itself is not touched until [`finish`](Self::finish).
    pub fn create(final_dir: impl AsRef<Path>) -> Result<Self, ReportError> {
        let final_dir = final_dir.as_ref().to_path_buf();
        let partial_dir = sibling(&final_dir, &format!(".partial-{}", std::process::id()))?;
        if partial_dir.exists() {
            std::fs::remove_dir_all(&partial_dir).map_err(|e| ReportError::io(&partial_dir, e))?;
        }
        std::fs::create_dir_all(&partial_dir).map_err(|e| ReportError::io(&partial_dir, e))?;
        Ok(Self {
            final_dir,
            partial_dir,
        })
    }

    /// Where to write the file `name` now (inside the partial folder).
    pub fn path(&self, name: impl AsRef<Path>) -> PathBuf {
        self.partial_dir.join(name)
    }

    /// The folder being written.
    pub fn partial_dir(&self) -> &Path {
        &self.partial_dir
    }

    /// Where the folder will be after `finish`.
    pub fn final_dir(&self) -> &Path {
        &self.final_dir
    }

    /// Publish: rename the partial folder to the final name, replacing any
    /// previous one. Returns the final path.
    pub fn finish(self) -> Result<PathBuf, ReportError> {
        let old = if self.final_dir.exists() {
            let old = sibling(&self.final_dir, &format!(".old-{}", std::process::id()))?;
            if old.exists() {
                std::fs::remove_dir_all(&old).map_err(|e| ReportError::io(&old, e))?;
            }
            std::fs::rename(&self.final_dir, &old)
                .map_err(|e| ReportError::io(&self.final_dir, e))?;
            Some(old)
        } else {
            None
        };
        if let Err(e) = std::fs::rename(&self.partial_dir, &self.final_dir) {
            // Put the previous result back so the final name is never empty
            // because of us; the new output stays in the partial folder.
            if let Some(old) = &old {
                let _ = std::fs::rename(old, &self.final_dir);
            }
            return Err(ReportError::io(&self.partial_dir, e));
        }
        if let Some(old) = old {
            // The new folder is already in place; a leftover `.old-*` is
            // clutter, not a failure of this run.
            let _ = std::fs::remove_dir_all(old);
        }
        Ok(self.final_dir)
    }

    /// Remove the partial folder and everything written into it.
    pub fn discard(self) -> Result<(), ReportError> {
        std::fs::remove_dir_all(&self.partial_dir)
            .map_err(|e| ReportError::io(&self.partial_dir, e))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_util::TempDir;

    fn names(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    #[test]
    fn final_appears_only_on_finish() {
        let tmp = TempDir::new("out");
        let final_dir = tmp.path().join("run");
        let out = OutputDir::create(&final_dir).unwrap();
        std::fs::write(out.path("a.txt"), "new").unwrap();
        assert!(!final_dir.exists());
        assert!(out.path("a.txt").starts_with(out.partial_dir()));
        assert_eq!(
            names(tmp.path()),
            [format!("run.partial-{}", std::process::id())]
        );
        assert_eq!(out.finish().unwrap(), final_dir);
        assert_eq!(names(tmp.path()), ["run"]);
        assert_eq!(
            std::fs::read_to_string(final_dir.join("a.txt")).unwrap(),
            "new"
        );
    }

    #[test]
    fn finish_replaces_previous_output_wholly() {
        let tmp = TempDir::new("out-replace");
        let final_dir = tmp.path().join("run");
        std::fs::create_dir(&final_dir).unwrap();
        std::fs::write(final_dir.join("stale.txt"), "old").unwrap();
        let out = OutputDir::create(&final_dir).unwrap();
        std::fs::write(out.path("a.txt"), "new").unwrap();
        // Until finish, the previous complete output is what is visible.
        assert!(final_dir.join("stale.txt").exists());
        out.finish().unwrap();
        assert_eq!(names(&final_dir), ["a.txt"]);
        assert_eq!(names(tmp.path()), ["run"]);
    }

    #[test]
    fn drop_without_finish_leaves_no_final_dir() {
        let tmp = TempDir::new("out-drop");
        let final_dir = tmp.path().join("run");
        {
            let out = OutputDir::create(&final_dir).unwrap();
            std::fs::write(out.path("a.txt"), "half").unwrap();
        }
        assert!(!final_dir.exists());
        let left = names(tmp.path());
        assert_eq!(left.len(), 1);
        assert!(left[0].starts_with("run.partial-"));

        let out = OutputDir::create(&final_dir).unwrap();
        assert!(names(out.partial_dir()).is_empty(), "partial not cleared");
        out.discard().unwrap();
        assert!(names(tmp.path()).is_empty());
    }

    #[test]
    fn nameless_final_dir_is_an_error() {
        assert!(matches!(
            OutputDir::create("/"),
            Err(ReportError::Invalid { .. })
        ));
    }
}
