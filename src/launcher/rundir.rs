//! The run directory: the resolved launch file the children read, their logs, PIDs and beats.
//! By default a fresh private directory (mode 0700, a random name under the system temp dir,
//! created atomically, so no existing directory or symlink there is used), removed after a
//! finished run and kept, with its logs, after any other end.

use anyhow::{Context, Result};
use std::path::{Path, PathBuf};

/// Where a run keeps its files. Dropped without [`RunDir::close`] (the run ended in an error),
/// a private directory is kept if a process wrote to its log, and removed if not.
#[derive(Debug)]
pub struct RunDir {
    path: PathBuf,
    /// A fresh directory of this run's; `None` for `--run-dir`, the user's, never removed.
    private: Option<tempfile::TempDir>,
}

impl RunDir {
    /// `given` (created if missing), or a new private directory named after `prefix`.
    pub fn create(given: Option<&Path>, prefix: &str) -> Result<Self> {
        if let Some(d) = given {
            std::fs::create_dir_all(d)
                .with_context(|| format!("creating run directory {}", d.display()))?;
            return Ok(Self {
                path: d.to_path_buf(),
                private: None,
            });
        }
        use std::os::unix::fs::PermissionsExt;
        let dir = tempfile::Builder::new()
            .prefix(&format!("rover-{prefix}-"))
            .permissions(std::fs::Permissions::from_mode(0o700))
            .tempdir()
            .with_context(|| {
                format!(
                    "creating a private run directory in {}",
                    std::env::temp_dir().display()
                )
            })?;
        Ok(Self {
            path: dir.path().to_path_buf(),
            private: Some(dir),
        })
    }

    /// The directory.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Ends the run's use of the directory: a private one is removed unless `keep` (the run did
    /// not finish: its logs tell why). Returns the path when the directory stays.
    pub fn close(mut self, keep: bool) -> Option<PathBuf> {
        match self.private.take() {
            None => Some(self.path.clone()),
            Some(d) if keep => Some(d.keep()),
            Some(d) => {
                if let Err(e) = d.close() {
                    tracing::warn!(
                        "cannot remove the run directory {}: {e}",
                        self.path.display()
                    );
                }
                None
            }
        }
    }
}

impl Drop for RunDir {
    fn drop(&mut self) {
        let Some(d) = self.private.take() else {
            return;
        };
        if has_logs(d.path()) {
            let kept = d.keep();
            tracing::warn!("process logs kept in {}", kept.display());
        }
    }
}

/// Whether `dir` holds a non-empty `*.log` file.
fn has_logs(dir: &Path) -> bool {
    std::fs::read_dir(dir).is_ok_and(|entries| {
        entries.flatten().any(|e| {
            e.path().extension().is_some_and(|x| x == "log")
                && e.metadata().is_ok_and(|m| m.len() > 0)
        })
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::os::unix::fs::PermissionsExt;

    #[test]
    fn a_private_run_directory_is_fresh_owner_only_and_removed_when_finished() {
        // Not a name a squatter could have made in advance: a directory or a symlink placed at
        // a predictable path is never used.
        let a = RunDir::create(None, "rdtest").unwrap();
        let b = RunDir::create(None, "rdtest").unwrap();
        assert_ne!(a.path(), b.path());
        let meta = std::fs::symlink_metadata(a.path()).unwrap();
        assert!(meta.is_dir());
        assert_eq!(meta.permissions().mode() & 0o777, 0o700);
        let path = a.path().to_path_buf();
        std::fs::write(path.join("x.log"), "x").unwrap();
        assert_eq!(a.close(false), None);
        assert!(!path.exists());
        let kept = b.close(true).unwrap();
        assert!(kept.is_dir());
        std::fs::remove_dir_all(kept).unwrap();
    }

    #[test]
    fn a_run_that_errs_keeps_its_directory_only_if_a_process_logged() {
        let quiet = RunDir::create(None, "rdtest").unwrap();
        let path = quiet.path().to_path_buf();
        std::fs::write(path.join("launch.resolved.toml"), "x").unwrap();
        drop(quiet);
        assert!(!path.exists());
        let logged = RunDir::create(None, "rdtest").unwrap();
        let path = logged.path().to_path_buf();
        std::fs::write(path.join("sensor.log"), "panicked").unwrap();
        drop(logged);
        assert!(path.join("sensor.log").is_file());
        std::fs::remove_dir_all(path).unwrap();
    }
}
