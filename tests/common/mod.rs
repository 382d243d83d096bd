//! Whole-stack test harness: runs `rover launch` with a per-test service prefix and a per-test
//! directory, and always cleans up (kills what is left by PID, removes the prefix's shared memory
//! and the directory, also when the test fails; `ROVER_KEEP_TEST_DIRS=1` keeps a failed test's
//! directories to look into).

#![allow(dead_code)]

pub mod campaign;
pub mod terrain;

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// The `rover` binary under test.
pub fn rover() -> Command {
    Command::new(env!("CARGO_BIN_EXE_rover"))
}

/// Whether a failed test keeps its directories: only when `ROVER_KEEP_TEST_DIRS` is set (their
/// paths are printed), so that a suite that fails leaves nothing in the temp directory either.
pub fn keep_after_failure(dir: &Path) -> bool {
    let keep = std::thread::panicking() && std::env::var_os("ROVER_KEEP_TEST_DIRS").is_some();
    if keep {
        eprintln!("kept {} (ROVER_KEEP_TEST_DIRS)", dir.display());
    }
    keep
}

/// A test's scratch directory, `rover-<tag>-<random>` in the temp directory (private and fresh),
/// removed when dropped, also when the test fails (unless [`keep_after_failure`]).
pub struct TempDir(Option<tempfile::TempDir>);

impl TempDir {
    /// A fresh, empty directory for `tag`.
    pub fn new(tag: &str) -> Self {
        let dir = tempfile::Builder::new()
            .prefix(&format!("rover-{tag}-"))
            .tempdir()
            .unwrap();
        Self(Some(dir))
    }

    /// The directory.
    pub fn path(&self) -> &Path {
        self.0.as_ref().map_or(Path::new(""), |d| d.path())
    }

    /// A path inside it.
    pub fn join(&self, name: impl AsRef<Path>) -> PathBuf {
        self.path().join(name)
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        if let Some(dir) = self.0.take()
            && keep_after_failure(dir.path())
        {
            let _ = dir.keep();
        }
    }
}

/// A run of the launcher owned by one test.
pub struct Run {
    /// Unique service prefix.
    pub prefix: String,
    /// Directory of the run: summary, MCAP, logs, PIDs.
    pub dir: PathBuf,
    child: Option<Child>,
}

impl Run {
    /// A fresh run named after the test.
    pub fn new(name: &str) -> Self {
        let prefix = format!("t{}_{name}", std::process::id());
        let dir = std::env::temp_dir().join(format!("rover-test-{prefix}"));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        Self {
            prefix,
            dir,
            child: None,
        }
    }

    /// Path of the run's MCAP file.
    pub fn mcap(&self) -> PathBuf {
        self.dir.join("trace.mcap")
    }

    /// Path of the summary JSON.
    pub fn summary_path(&self) -> PathBuf {
        self.dir.join("summary.json")
    }

    /// The `rover launch` command of this run with extra `--set` overrides.
    pub fn command(&self, sets: &[&str]) -> Command {
        let mut c = rover();
        c.current_dir(env!("CARGO_MANIFEST_DIR"))
            .arg("launch")
            .arg("launch.toml")
            .arg("--quiet")
            .arg("--run-dir")
            .arg(self.dir.join("logs"))
            .arg("--summary-json")
            .arg(self.summary_path())
            .arg("--set")
            .arg(format!("stack.prefix={}", self.prefix))
            .arg("--set")
            .arg(format!("recorder.path=\"{}\"", self.mcap().display()));
        for s in sets {
            c.arg("--set").arg(s);
        }
        c.stdout(Stdio::piped()).stderr(Stdio::piped());
        c
    }

    /// Starts the launcher in the background.
    pub fn spawn(&mut self, sets: &[&str]) {
        self.spawn_with_env(sets, &[]);
    }

    /// Starts the launcher in the background with extra environment variables (which its
    /// children inherit).
    pub fn spawn_with_env(&mut self, sets: &[&str], env: &[(&str, &str)]) {
        let mut c = self.command(sets);
        c.envs(env.iter().copied());
        self.child = Some(c.spawn().expect("spawn rover launch"));
    }

    /// Waits for the background launcher (bounded) and returns (success, stdout, stderr).
    pub fn wait(&mut self, limit: Duration) -> (bool, String, String) {
        let (code, out, err) = self.wait_code(limit);
        (code == Some(0), out, err)
    }

    /// As [`Run::wait`], with the launcher's exit code (`None`: ended by a signal).
    pub fn wait_code(&mut self, limit: Duration) -> (Option<i32>, String, String) {
        let mut child = self.child.take().expect("no run in progress");
        let start = Instant::now();
        loop {
            if let Some(_status) = child.try_wait().unwrap() {
                let out = child.wait_with_output().unwrap();
                return (
                    out.status.code(),
                    String::from_utf8_lossy(&out.stdout).into(),
                    String::from_utf8_lossy(&out.stderr).into(),
                );
            }
            if start.elapsed() > limit {
                let _ = child.kill();
                let out = child.wait_with_output().unwrap();
                panic!(
                    "rover launch did not end within {limit:?}\nstderr:\n{}",
                    String::from_utf8_lossy(&out.stderr)
                );
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// Sends `signal` to the launcher (e.g. SIGINT, as Ctrl-C would).
    pub fn signal_launcher(&self, signal: i32) {
        let child = self.child.as_ref().expect("no run in progress");
        // SAFETY: the launcher this test started.
        unsafe { libc::kill(child.id() as i32, signal) };
    }

    /// SIGKILLs the launcher (no chance to clean up: its children must die by themselves).
    pub fn kill_launcher(&mut self) {
        if let Some(mut c) = self.child.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }

    /// Runs the launcher to completion.
    pub fn run(&mut self, sets: &[&str], limit: Duration) -> (bool, String, String) {
        self.spawn(sets);
        self.wait(limit)
    }

    /// The summary JSON written by the launcher.
    pub fn summary(&self) -> serde_json::Value {
        let text = std::fs::read_to_string(self.summary_path()).expect("summary.json");
        serde_json::from_str(&text).unwrap()
    }

    /// PIDs of the launcher's children, as it last wrote them.
    pub fn pids(&self) -> Option<serde_json::Value> {
        let text = std::fs::read_to_string(self.dir.join("logs").join("pids.json")).ok()?;
        serde_json::from_str(&text).ok()
    }

    /// Processes still alive whose command line mentions this run's directory.
    pub fn leftover_processes(&self) -> Vec<u32> {
        rover_runtime::processes_naming(&self.dir)
    }
}

impl Drop for Run {
    fn drop(&mut self) {
        if let Some(mut c) = self.child.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
        for pid in self.leftover_processes() {
            // SAFETY: killing a process this test started (its command line names our directory).
            unsafe { libc::kill(pid as i32, libc::SIGKILL) };
        }
        std::thread::sleep(Duration::from_millis(50));
        rover_runtime::cleanup_run(&self.prefix);
        if !keep_after_failure(&self.dir) {
            let _ = std::fs::remove_dir_all(&self.dir);
        }
    }
}

/// Generous bound on any one whole-stack run in these tests (a loaded two-core machine).
pub const LIMIT: Duration = Duration::from_secs(240);

/// Asserts that a finished run left nothing behind: no process, no shared memory.
pub fn assert_clean(run: &Run) {
    assert!(
        run.leftover_processes().is_empty(),
        "processes left: {:?}",
        run.leftover_processes()
    );
    let files = rover_runtime::run_files(&run.prefix);
    assert!(files.is_empty(), "shared-memory resources left: {files:?}");
}

/// Waits until the run's simulator has published tick `tick` (read from the run's own ground
/// truth, so a fault lands at the same point of the run however fast or loaded the machine is).
/// Its node joins the run only once the simulator is ticking (the launcher writes `ticking` in
/// its run directory): a node before the launcher's checks makes it refuse the prefix as taken,
/// and an extra subscriber before the first tick could let the simulator start before the
/// recorder listens.
pub fn wait_for_tick(run: &Run, tick: u64, start: Instant) {
    while !run.dir.join("logs").join("ticking").exists() {
        assert!(start.elapsed() < LIMIT, "the run never started ticking");
        std::thread::sleep(Duration::from_millis(5));
    }
    let rt = rover_runtime::Runtime::new(&run.prefix, "tick-watch").expect("watch node");
    let mut truth = rt
        .reader::<shm_types::SimTruth>(&shm_types::SIM_TRUTH, 2)
        .expect("watch sim/truth");
    loop {
        assert!(start.elapsed() < LIMIT, "the run never reached tick {tick}");
        if truth
            .latest()
            .expect("read sim/truth")
            .is_some_and(|t| t.header.tick >= tick)
        {
            return;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// The pid of a process of the run, once the launcher has written it.
pub fn pid_of(run: &Run, name: &str, start: Instant) -> u64 {
    loop {
        if let Some(p) = run.pids().and_then(|p| p[name].as_u64()) {
            return p;
        }
        assert!(start.elapsed() < Duration::from_secs(60), "no pids.json");
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Sends `signal` to a process of this test's own run.
pub fn signal(pid: u64, signal: i32) {
    // SAFETY: a process of this test's own run (its pid from the run's pids.json).
    unsafe { libc::kill(pid as i32, signal) };
}

/// Reads a JSON number array.
pub fn f64s(v: &serde_json::Value) -> Vec<f64> {
    v.as_array()
        .expect("array")
        .iter()
        .map(|x| x.as_f64().expect("number"))
        .collect()
}

/// Whether a path exists (for messages).
pub fn exists(p: &Path) -> bool {
    p.exists()
}
