//! Child processes: spawned in their own process group with a parent-death guard, restarted by
//! policy with backoff, stopped with SIGTERM then SIGKILL.

use anyhow::{Context, Result};
use rover_config::{ProcessEntry, RestartPolicy};
use std::os::unix::process::{CommandExt, ExitStatusExt};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

/// One supervised process.
#[derive(Debug)]
pub struct Supervised {
    /// Its launch entry.
    pub entry: ProcessEntry,
    child: Option<Child>,
    /// Restarts so far.
    pub restarts: u32,
    restart_at: Option<Instant>,
    /// Set once it exited and will not be restarted.
    pub gave_up: Option<String>,
}

/// What happened to a child since the last poll.
#[derive(Debug)]
pub enum Event {
    /// It exited; it will be restarted at the given time.
    Exited {
        /// Process name.
        name: String,
        /// How it ended.
        status: String,
        /// Whether a restart is scheduled.
        will_restart: bool,
    },
    /// It was started again.
    Restarted {
        /// Process name.
        name: String,
        /// New PID.
        pid: u32,
        /// Restart count.
        count: u32,
    },
}

/// The set of children of one run.
#[derive(Debug)]
pub struct Supervisor {
    exe: PathBuf,
    launch_file: PathBuf,
    log_dir: PathBuf,
    /// The children, in start order.
    pub procs: Vec<Supervised>,
}

fn describe(status: ExitStatus) -> String {
    match (status.code(), status.signal()) {
        (Some(c), _) => format!("exit code {c}"),
        (None, Some(s)) => format!("signal {s}"),
        _ => "unknown status".into(),
    }
}

fn failed(status: ExitStatus) -> bool {
    !status.success()
}

impl Supervisor {
    /// Prepares the children of a run (nothing is started yet).
    pub fn new(entries: Vec<ProcessEntry>, launch_file: &Path, log_dir: &Path) -> Result<Self> {
        let exe = std::env::current_exe().context("locating the rover executable")?;
        Ok(Self {
            exe,
            launch_file: launch_file.to_path_buf(),
            log_dir: log_dir.to_path_buf(),
            procs: entries
                .into_iter()
                .map(|entry| Supervised {
                    entry,
                    child: None,
                    restarts: 0,
                    restart_at: None,
                    gave_up: None,
                })
                .collect(),
        })
    }

    fn spawn(&self, name: &str, restarts: u32) -> Result<Child> {
        let log = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(self.log_dir.join(format!("{name}.log")))
            .with_context(|| format!("opening the log of {name} in {}", self.log_dir.display()))?;
        let parent = std::process::id();
        let mut cmd = Command::new(&self.exe);
        cmd.arg("run")
            .arg(name)
            .arg("--launch")
            .arg(&self.launch_file)
            .env("ROVER_RESTARTS", restarts.to_string())
            .env("ROVER_PARENT_PID", parent.to_string())
            .stdin(Stdio::null())
            .stdout(log.try_clone()?)
            .stderr(log);
        // SAFETY: only async-signal-safe calls (setpgid, prctl, getppid, _exit) run between fork
        // and exec.
        unsafe {
            cmd.pre_exec(move || {
                libc::setpgid(0, 0);
                libc::prctl(
                    libc::PR_SET_PDEATHSIG,
                    libc::SIGKILL as libc::c_ulong,
                    0,
                    0,
                    0,
                );
                if libc::getppid() as u32 != parent {
                    libc::_exit(1);
                }
                Ok(())
            });
        }
        cmd.spawn()
            .with_context(|| format!("starting `rover run {name}`"))
    }

    /// Starts every process.
    pub fn start_all(&mut self) -> Result<()> {
        for i in 0..self.procs.len() {
            let name = self.procs[i].entry.name.clone();
            let child = self.spawn(&name, 0)?;
            tracing::debug!(process = %name, pid = child.id(), "started");
            self.procs[i].child = Some(child);
        }
        Ok(())
    }

    /// PIDs of the running children, by name.
    pub fn pids(&self) -> Vec<(String, u32)> {
        self.procs
            .iter()
            .filter_map(|p| p.child.as_ref().map(|c| (p.entry.name.clone(), c.id())))
            .collect()
    }

    /// Reaps exited children, schedules and performs restarts. `before_restart` runs before a
    /// process is started again (the launcher cleans the dead node's resources there).
    pub fn poll(&mut self, mut before_restart: impl FnMut(&str)) -> Result<Vec<Event>> {
        let mut events = Vec::new();
        for i in 0..self.procs.len() {
            let p = &mut self.procs[i];
            if let Some(child) = p.child.as_mut()
                && let Some(status) = child.try_wait()?
            {
                p.child = None;
                let wanted = match p.entry.restart {
                    RestartPolicy::Never => false,
                    RestartPolicy::OnFailure => failed(status),
                    RestartPolicy::Always => true,
                };
                let will_restart = wanted && p.restarts < p.entry.max_restarts;
                if will_restart {
                    let backoff = Duration::from_millis(100 * (1u64 << p.restarts.min(4)));
                    p.restart_at = Some(Instant::now() + backoff);
                } else {
                    p.gave_up = Some(describe(status));
                }
                events.push(Event::Exited {
                    name: p.entry.name.clone(),
                    status: describe(status),
                    will_restart,
                });
            }
            let due = self.procs[i]
                .restart_at
                .is_some_and(|t| Instant::now() >= t);
            if due {
                let name = self.procs[i].entry.name.clone();
                before_restart(&name);
                let count = self.procs[i].restarts + 1;
                let child = self.spawn(&name, count)?;
                let pid = child.id();
                let p = &mut self.procs[i];
                p.child = Some(child);
                p.restarts = count;
                p.restart_at = None;
                events.push(Event::Restarted { name, pid, count });
            }
        }
        Ok(events)
    }

    /// Whether the named process is running.
    pub fn running(&self, name: &str) -> bool {
        self.procs
            .iter()
            .any(|p| p.entry.name == name && p.child.is_some())
    }

    /// Total restarts of all processes.
    pub fn total_restarts(&self) -> u32 {
        self.procs.iter().map(|p| p.restarts).sum()
    }

    /// Stops the named processes: SIGTERM to each process group, SIGKILL after `grace`.
    pub fn stop(&mut self, names: &[&str], grace: Duration) {
        for p in self.procs.iter_mut() {
            p.restart_at = None;
            if let Some(c) = p.child.as_ref()
                && names.contains(&p.entry.name.as_str())
            {
                // SAFETY: signalling a process group we created.
                unsafe { libc::kill(-(c.id() as i32), libc::SIGTERM) };
            }
        }
        let deadline = Instant::now() + grace;
        loop {
            let mut alive = false;
            for p in self.procs.iter_mut() {
                if !names.contains(&p.entry.name.as_str()) {
                    continue;
                }
                if let Some(c) = p.child.as_mut() {
                    match c.try_wait() {
                        Ok(Some(_)) | Err(_) => p.child = None,
                        Ok(None) => alive = true,
                    }
                }
            }
            if !alive {
                return;
            }
            if Instant::now() >= deadline {
                break;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        for p in self.procs.iter_mut() {
            if !names.contains(&p.entry.name.as_str()) {
                continue;
            }
            if let Some(mut c) = p.child.take() {
                tracing::warn!(process = %p.entry.name, "did not stop within {grace:?}: SIGKILL");
                // SAFETY: as above.
                unsafe { libc::kill(-(c.id() as i32), libc::SIGKILL) };
                let _ = c.wait();
            }
        }
    }

    /// Stops every process: the recorder first, while the publishers are alive (a publisher that
    /// exits takes its unread samples with it); it drains its buffers before it exits.
    pub fn stop_all(&mut self, grace: Duration) {
        let others: Vec<String> = self
            .procs
            .iter()
            .map(|p| p.entry.name.clone())
            .filter(|n| n != "recorder")
            .collect();
        let others: Vec<&str> = others.iter().map(String::as_str).collect();
        self.stop(&["recorder"], grace);
        self.stop(&others, grace);
    }
}

impl Drop for Supervisor {
    fn drop(&mut self) {
        self.stop_all(Duration::from_secs(2));
    }
}
