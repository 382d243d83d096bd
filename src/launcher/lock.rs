//! One launch per run prefix on this machine, and one per trace path: an exclusive `flock` on an
//! owner-only file named after the prefix, in iceoryx2's root directory (`/tmp/iceoryx2/`, the
//! same for every launch whatever its environment), and one beside the trace. The lock is atomic: of launches started together with one prefix,
//! exactly one acquires it, and it is released by the kernel however its holder ends.
//!
//! ```ignore
//! let _lock = RunLock::acquire(&cfg.stack.prefix)?; // held for the whole run
//! ```
//!
//! Dropping the lock removes its file while still holding it. A launch that opened the file
//! before it was removed finds, once it holds the lock, that the path no longer names the file it
//! locked, and starts again with a fresh file, so a removed file never hides a live lock.

use anyhow::{Context, Result, bail};
use std::fs::{File, OpenOptions};
use std::os::fd::AsRawFd;
use std::os::unix::fs::{DirBuilderExt, MetadataExt, OpenOptionsExt};
use std::path::{Path, PathBuf};

/// The lock of one run prefix, held until dropped.
#[derive(Debug)]
pub struct RunLock {
    /// The locked file: closing it (after [`Drop`] removed its path) releases the lock.
    locked: File,
    path: PathBuf,
}

/// The directory of the lock files: iceoryx2's root directory.
fn lock_dir() -> PathBuf {
    let config = iceoryx2::prelude::Config::default();
    PathBuf::from(config.global.root_path().to_string())
}

/// The lock file of `prefix`. Its name never starts with `iox2_`, so clean-up of a run's
/// iceoryx2 files never removes it.
pub fn lock_path(prefix: &str) -> PathBuf {
    lock_dir().join(format!("rover-run-{prefix}.lock"))
}

/// `flock(LOCK_EX | LOCK_NB)`: Ok(true) locked, Ok(false) held by someone else.
fn try_lock(file: &File) -> std::io::Result<bool> {
    loop {
        // SAFETY: `file` is an open descriptor owned by this process for the whole call.
        if unsafe { libc::flock(file.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) } == 0 {
            return Ok(true);
        }
        let e = std::io::Error::last_os_error();
        match e.raw_os_error() {
            Some(libc::EINTR) => continue,
            Some(libc::EWOULDBLOCK) => return Ok(false),
            _ => return Err(e),
        }
    }
}

impl RunLock {
    /// Takes the lock of `prefix`, or fails at once if another launch holds it. The error says
    /// which prefix is in use and to choose another.
    pub fn acquire(prefix: &str) -> Result<RunLock> {
        let path = lock_path(prefix);
        let dir = lock_dir();
        // With the permissions iceoryx2 gives it when it creates it first.
        std::fs::DirBuilder::new()
            .recursive(true)
            .mode(0o750)
            .create(&dir)
            .with_context(|| format!("cannot create the lock directory {}", dir.display()))?;
        match Self::try_acquire(path.clone())? {
            Some(lock) => Ok(lock),
            None => bail!(
                "another run with stack.prefix = \"{prefix}\" is active (it holds {}); \
                 choose another prefix, e.g. --set stack.prefix={prefix}2",
                path.display()
            ),
        }
    }

    /// Takes the lock of the trace at `trace` for the run of `prefix` (one run writes a trace
    /// path at a time: two would interleave their segments in one file), or fails at once
    /// naming the run that holds it. The lock file, `.<trace name>.lock` beside the trace,
    /// holds the holder's prefix and PID.
    pub fn acquire_trace(trace: &Path, prefix: &str) -> Result<RunLock> {
        let name = trace
            .file_name()
            .map_or_else(|| "trace".into(), |n| n.to_string_lossy().into_owned());
        let path = trace.with_file_name(format!(".{name}.lock"));
        match Self::try_acquire(path.clone())? {
            Some(lock) => {
                let mut f = &lock.locked;
                f.set_len(0)
                    .and_then(|()| {
                        use std::io::Write;
                        writeln!(f, "stack.prefix = \"{prefix}\", pid {}", std::process::id())
                    })
                    .with_context(|| format!("cannot write {}", path.display()))?;
                Ok(lock)
            }
            None => {
                let holder = std::fs::read_to_string(&path).unwrap_or_default();
                let holder = match holder.trim() {
                    "" => "another run".to_string(),
                    h => format!("the run of {h}"),
                };
                bail!(
                    "recorder.path: `{}` is being written by {holder} (it holds {}); give this \
                     run a trace of its own, e.g. --set recorder.path=\"runs/{prefix}.mcap\"",
                    trace.display(),
                    path.display()
                )
            }
        }
    }

    /// The lock at `path`, or `None` at once if someone else holds it.
    fn try_acquire(path: PathBuf) -> Result<Option<RunLock>> {
        loop {
            let file = OpenOptions::new()
                .read(true)
                .write(true)
                .create(true)
                .truncate(false)
                .mode(0o600)
                .custom_flags(libc::O_CLOEXEC | libc::O_NOFOLLOW)
                .open(&path)
                .with_context(|| format!("cannot open the lock {}", path.display()))?;
            if !try_lock(&file).with_context(|| format!("cannot lock {}", path.display()))? {
                return Ok(None);
            }
            // Locked; but the holder before may have removed the file after this open, and a
            // third launch may hold a new file at the path. Only the file the path names counts.
            let held = file
                .metadata()
                .with_context(|| format!("cannot inspect {}", path.display()))?;
            match std::fs::symlink_metadata(&path) {
                Ok(now) if now.dev() == held.dev() && now.ino() == held.ino() => {
                    return Ok(Some(RunLock { locked: file, path }));
                }
                Ok(_) => continue,
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => continue,
                Err(e) => {
                    return Err(e).with_context(|| format!("cannot inspect {}", path.display()));
                }
            }
        }
    }

    /// The lock file.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

impl Drop for RunLock {
    fn drop(&mut self) {
        // Removed while the lock is still held (the file closes after this): a launch waiting
        // on the old file sees it gone and retries with a new one.
        let _ = std::fs::remove_file(&self.path);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::{Arc, Barrier};

    fn prefix(tag: &str) -> String {
        format!("locktest_{tag}_{}", std::process::id())
    }

    #[test]
    fn a_second_acquire_fails_while_the_first_is_held() {
        let p = prefix("second");
        let first = RunLock::acquire(&p).unwrap();
        let e = RunLock::acquire(&p).unwrap_err().to_string();
        assert!(
            e.contains(&format!("stack.prefix = \"{p}\"")) && e.contains("choose another prefix"),
            "{e}"
        );
        assert!(RunLock::acquire(&prefix("other")).is_ok());
        drop(first);
    }

    #[test]
    fn a_trace_path_is_held_by_one_run_and_the_refusal_names_it() {
        let dir = tempfile::tempdir().unwrap();
        let trace = dir.path().join("t.mcap");
        let first = RunLock::acquire_trace(&trace, "a").unwrap();
        assert_eq!(first.path(), dir.path().join(".t.mcap.lock"));
        let e = RunLock::acquire_trace(&trace, "b").unwrap_err().to_string();
        let pid = std::process::id();
        assert!(
            e.starts_with(&format!(
                "recorder.path: `{}` is being written by the run of stack.prefix = \"a\", pid {pid}",
                trace.display()
            )),
            "{e}"
        );
        drop(first);
        assert!(RunLock::acquire_trace(&trace, "b").is_ok());
    }

    #[test]
    fn after_drop_the_file_is_gone_and_the_prefix_free() {
        let p = prefix("drop");
        let lock = RunLock::acquire(&p).unwrap();
        let path = lock.path().to_path_buf();
        let mode = std::fs::metadata(&path).unwrap().mode();
        assert_eq!(mode & 0o077, 0, "{} has mode {mode:o}", path.display());
        drop(lock);
        assert!(!path.exists(), "{} left behind", path.display());
        let again = RunLock::acquire(&p).unwrap();
        assert_eq!(again.path(), path);
        drop(again);
        assert!(!path.exists());
    }

    #[test]
    fn of_launches_racing_for_one_prefix_exactly_one_wins() {
        const N: usize = 16;
        for round in 0..20 {
            let p = prefix(&format!("race{round}"));
            let start = Arc::new(Barrier::new(N));
            let held = Arc::new(Barrier::new(N));
            let threads: Vec<_> = (0..N)
                .map(|_| {
                    let (p, start, held) = (p.clone(), start.clone(), held.clone());
                    std::thread::spawn(move || {
                        start.wait();
                        let lock = RunLock::acquire(&p);
                        // Every thread has tried before any winner lets go.
                        held.wait();
                        lock.is_ok()
                    })
                })
                .collect();
            let wins = threads
                .into_iter()
                .map(|t| t.join().unwrap())
                .filter(|&w| w)
                .count();
            assert_eq!(wins, 1, "round {round}");
            assert!(!lock_path(&p).exists());
        }
    }

    #[test]
    fn a_lock_released_while_others_retry_is_never_held_twice() {
        // Holders drop as soon as they win, so later threads meet removed and recreated files;
        // at no moment may two threads hold the prefix.
        use std::sync::atomic::{AtomicUsize, Ordering};
        let p = prefix("churn");
        let holders = Arc::new(AtomicUsize::new(0));
        let threads: Vec<_> = (0..8)
            .map(|_| {
                let (p, holders) = (p.clone(), holders.clone());
                std::thread::spawn(move || {
                    for _ in 0..1000 {
                        if let Ok(lock) = RunLock::acquire(&p) {
                            assert_eq!(holders.fetch_add(1, Ordering::SeqCst), 0);
                            std::thread::yield_now();
                            holders.fetch_sub(1, Ordering::SeqCst);
                            drop(lock);
                        }
                    }
                })
            })
            .collect();
        for t in threads {
            t.join().unwrap();
        }
        assert!(!lock_path(&p).exists());
    }
}
