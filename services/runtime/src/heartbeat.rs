//! Signs of progress for the launcher's hang detection: a counter in a small shared file that a
//! process's loop advances every time it waits ([`crate::Input::wait`], [`crate::Metronome::wait`]
//! and the waits built on them, which never block longer than [`BEAT_SLICE`] at a time).
//!
//! A process alive but stopped (SIGSTOP), deadlocked or stuck in a computation stops the
//! counter; the launcher, which maps the same file, sees it stand still and treats the process
//! as crashed. The counter lives outside iceoryx2 so that it says nothing about the data flow: a
//! controller idling because the estimator is down still waits, and still beats.
//!
//! ```no_run
//! // The launcher's side: one file per incarnation, handed to the child in its environment.
//! let path = std::path::Path::new("/tmp/run/estimator.0.beat");
//! let watch = rover_runtime::Heartbeat::create(path)?;
//! // ... spawn the child with ROVER_HEARTBEAT=<path> ...
//! let beats = watch.count();
//! # let _ = beats;
//! # Ok::<(), std::io::Error>(())
//! ```

use std::fs::OpenOptions;
use std::os::fd::AsRawFd;
use std::path::Path;
use std::sync::OnceLock;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

/// The environment variable naming a child's heartbeat file.
pub const HEARTBEAT_ENV: &str = "ROVER_HEARTBEAT";

/// The longest any wait of the runtime blocks between two beats.
pub const BEAT_SLICE: Duration = Duration::from_millis(100);

/// A shared-memory mapping of one heartbeat counter.
#[derive(Debug)]
pub struct Heartbeat {
    ptr: *mut AtomicU64,
}

// SAFETY: the mapping is only ever accessed through the atomic it holds.
unsafe impl Send for Heartbeat {}
// SAFETY: as above.
unsafe impl Sync for Heartbeat {}

impl Heartbeat {
    /// Creates (or empties) the counter file at `path`, owner-only, and maps it: the launcher's
    /// side.
    pub fn create(path: &Path) -> std::io::Result<Self> {
        use std::os::unix::fs::OpenOptionsExt;
        let file = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(true)
            .mode(0o600)
            .open(path)?;
        file.set_len(8)?;
        Self::map(&file)
    }

    /// Maps an existing counter file: the child's side.
    pub fn open(path: &Path) -> std::io::Result<Self> {
        let file = OpenOptions::new().read(true).write(true).open(path)?;
        if file.metadata()?.len() < 8 {
            return Err(std::io::Error::new(
                std::io::ErrorKind::InvalidData,
                format!("{}: not a heartbeat file", path.display()),
            ));
        }
        Self::map(&file)
    }

    fn map(file: &std::fs::File) -> std::io::Result<Self> {
        // SAFETY: a fresh shared mapping of 8 bytes of a file that has them; the pointer is
        // page-aligned and stays valid until `munmap` in Drop (closing the file keeps it).
        let ptr = unsafe {
            libc::mmap(
                std::ptr::null_mut(),
                8,
                libc::PROT_READ | libc::PROT_WRITE,
                libc::MAP_SHARED,
                file.as_raw_fd(),
                0,
            )
        };
        if ptr == libc::MAP_FAILED {
            return Err(std::io::Error::last_os_error());
        }
        Ok(Self {
            ptr: ptr.cast::<AtomicU64>(),
        })
    }

    fn counter(&self) -> &AtomicU64 {
        // SAFETY: `ptr` is a live, aligned mapping of 8 bytes (see `map`).
        unsafe { &*self.ptr }
    }

    /// Beats so far.
    pub fn count(&self) -> u64 {
        self.counter().load(Ordering::Relaxed)
    }

    /// One beat.
    pub fn beat(&self) {
        self.counter().fetch_add(1, Ordering::Relaxed);
    }
}

impl Drop for Heartbeat {
    fn drop(&mut self) {
        // SAFETY: unmapping the mapping made in `map`, once.
        unsafe { libc::munmap(self.ptr.cast(), 8) };
    }
}

/// This process's heartbeat, from [`HEARTBEAT_ENV`] (none when it is not set or unusable).
fn own() -> Option<&'static Heartbeat> {
    static OWN: OnceLock<Option<Heartbeat>> = OnceLock::new();
    OWN.get_or_init(|| {
        let path = std::env::var_os(HEARTBEAT_ENV)?;
        match Heartbeat::open(Path::new(&path)) {
            Ok(h) => Some(h),
            Err(e) => {
                tracing::warn!("no heartbeat for the launcher's hang detection: {e}");
                None
            }
        }
    })
    .as_ref()
}

/// One beat of this process's heartbeat (nothing when it has none). The runtime's waits call
/// it; a loop that computes for long stretches without waiting should call it too.
pub fn beat() {
    if let Some(h) = own() {
        h.beat();
        if let Some((hang, at)) = injected_hang()
            && h.count() >= at
        {
            hang.enter();
        }
    }
}

/// Fault injection for the hang tests: `<process>:<block|spin>:<beats>` makes the first
/// incarnation of that process (named by [`PROCESS_ENV`], which the launcher sets) block for
/// ever on a futex, or spin for ever, at that beat: a deadlocked and a livelocked loop, as the
/// launcher's hang detection has to tell them from a starved one.
pub const FAULT_HANG_ENV: &str = "ROVER_FAULT_HANG";
/// The name of the process the launcher started, and the incarnation's restart count.
pub const PROCESS_ENV: &str = "ROVER_PROCESS";

/// How an injected hang holds the loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Hang {
    /// Asleep on a futex that nobody wakes: deadlocked.
    Block,
    /// Running without end: livelocked.
    Spin,
}

impl Hang {
    fn enter(self) -> ! {
        tracing::warn!("{FAULT_HANG_ENV}: hanging ({self:?}) on purpose");
        loop {
            match self {
                Hang::Block => std::thread::park(),
                Hang::Spin => std::hint::spin_loop(),
            }
        }
    }
}

/// The hang [`FAULT_HANG_ENV`] asks of this incarnation, and at which beat.
fn injected_hang() -> Option<(Hang, u64)> {
    static HANG: OnceLock<Option<(Hang, u64)>> = OnceLock::new();
    *HANG.get_or_init(|| {
        let spec = std::env::var(FAULT_HANG_ENV).ok()?;
        let me = std::env::var(PROCESS_ENV).ok()?;
        let first = std::env::var("ROVER_RESTARTS").is_ok_and(|r| r == "0");
        parse_hang(&spec, &me).filter(|_| first)
    })
}

/// `<process>:<block|spin>:<beats>` for process `me`; anything else, or another process: none.
fn parse_hang(spec: &str, me: &str) -> Option<(Hang, u64)> {
    let mut f = spec.split(':');
    let (who, how, at) = (f.next()?, f.next()?, f.next()?.parse().ok()?);
    let hang = match how {
        "block" => Hang::Block,
        "spin" => Hang::Spin,
        _ => return None,
    };
    (who == me && f.next().is_none()).then_some((hang, at))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_injected_hang_names_its_process_and_beat() {
        assert_eq!(
            parse_hang("estimator:spin:200", "estimator"),
            Some((Hang::Spin, 200))
        );
        assert_eq!(
            parse_hang("sensor:block:5", "sensor"),
            Some((Hang::Block, 5))
        );
        assert_eq!(parse_hang("sensor:block:5", "estimator"), None);
        for bad in [
            "sensor",
            "sensor:nap:5",
            "sensor:block",
            "sensor:block:x",
            "a:block:1:2",
        ] {
            assert_eq!(parse_hang(bad, "sensor"), None, "{bad}");
        }
    }

    #[test]
    fn beats_of_one_mapping_are_seen_through_another() {
        let path = std::env::temp_dir().join(format!("rover-beat-{}", std::process::id()));
        let watch = Heartbeat::create(&path).unwrap();
        let child = Heartbeat::open(&path).unwrap();
        assert_eq!(watch.count(), 0);
        for _ in 0..3 {
            child.beat();
        }
        assert_eq!(watch.count(), 3);
        drop(child);
        // A new incarnation's file starts from zero.
        let again = Heartbeat::create(&path).unwrap();
        assert_eq!(again.count(), 0);
        let _ = std::fs::remove_file(&path);
        let bad = std::env::temp_dir().join(format!("rover-beat-bad-{}", std::process::id()));
        std::fs::write(&bad, b"x").unwrap();
        assert!(Heartbeat::open(&bad).is_err());
        let _ = std::fs::remove_file(&bad);
    }
}
