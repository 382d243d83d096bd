//! Child processes: spawned in their own process group with a parent-death guard, watched for
//! progress through their heartbeats, restarted by policy with backoff, stopped in an order
//! that loses nothing of the trace.

use anyhow::{Context, Result};
use rover_config::{Process, ProcessEntry, RestartPolicy};
use rover_runtime::{HEARTBEAT_ENV, Heartbeat};
use std::io::{Read, Seek, SeekFrom};
use std::os::unix::process::{CommandExt, ExitStatusExt};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

/// The first restart's delay; it doubles with each restart of a process that died within
/// [`QUICK_DEATH`] of its start (a crash loop), up to [`MAX_BACKOFF`], and is back to this after a
/// process that ran longer.
const FIRST_BACKOFF: Duration = Duration::from_millis(100);
/// See [`FIRST_BACKOFF`].
const QUICK_DEATH: Duration = Duration::from_secs(1);
/// See [`FIRST_BACKOFF`].
const MAX_BACKOFF: Duration = Duration::from_millis(1600);
/// The longest line of a child's log quoted in an event.
const MAX_QUOTE: usize = 600;

/// One supervised process.
#[derive(Debug)]
pub struct Supervised {
    /// Its launch entry.
    pub entry: ProcessEntry,
    child: Option<Child>,
    /// Restarts so far.
    pub restarts: u32,
    restart_at: Option<Instant>,
    backoff: Duration,
    /// Set once it exited and will not be restarted: why.
    pub gave_up: Option<String>,
    started: Instant,
    /// Where this incarnation's lines of the log start.
    log_offset: u64,
    beat: Option<Watch>,
    /// Set when the launcher killed it for a hang: how long it had made no progress.
    hung: Option<Duration>,
}

/// The launcher's view of a child's heartbeat.
#[derive(Debug)]
struct Watch {
    file: PathBuf,
    heartbeat: Heartbeat,
    count: u64,
    since: Instant,
    /// The child's scheduling at `since` (`None`: unknown).
    sched_at_since: Option<super::starvation::Sched>,
    /// Its starvation since `since` is reported.
    starved_told: bool,
}

/// What happened to a child since the last poll.
#[derive(Debug, Clone, PartialEq)]
pub enum Event {
    /// It exited.
    Exited {
        /// Which process.
        name: Process,
        /// How it ended, with its own last error message when it printed one.
        status: String,
        /// Whether a restart is scheduled.
        will_restart: bool,
    },
    /// It made no progress for longer than its `hang_timeout_ms` and was killed.
    Hung {
        /// Which process.
        name: Process,
        /// Its PID.
        pid: u32,
        /// How long it had made no progress.
        silent: Duration,
        /// Why it counts as hung (stopped, blocked, spinning).
        why: String,
    },
    /// It made no progress for longer than its `hang_timeout_ms` while runnable and hardly
    /// scheduled: starved by a busy machine, not killed. Reported once per silence.
    Starved {
        /// Which process.
        name: Process,
        /// Its PID.
        pid: u32,
        /// How long it had made no progress when it was found starved.
        silent: Duration,
        /// Its time on a CPU meanwhile.
        ran: Duration,
    },
    /// It was started again.
    Restarted {
        /// Which process.
        name: Process,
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
    run_dir: PathBuf,
    startup_timeout: Duration,
    /// Environment variables of every child.
    env: Vec<(String, String)>,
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

/// The delay before the next restart of a process whose incarnation lived `lived`, after
/// `restarts` restarts with the last delay `prev`: doubled while it keeps dying within
/// [`QUICK_DEATH`] of its start (a crash loop), capped at [`MAX_BACKOFF`]; the first delay
/// again after one that lived longer, and for the first restart.
fn next_backoff(prev: Duration, lived: Duration, restarts: u32) -> Duration {
    if lived < QUICK_DEATH && restarts > 0 {
        (prev * 2).min(MAX_BACKOFF)
    } else {
        FIRST_BACKOFF
    }
}

/// The last `error: …` line a child wrote to its log since `offset` (its own message: what
/// `rover run` prints when it fails).
fn last_error(log: &Path, offset: u64) -> Option<String> {
    let mut f = std::fs::File::open(log).ok()?;
    f.seek(SeekFrom::Start(offset)).ok()?;
    let mut text = String::new();
    f.take(1 << 20).read_to_string(&mut text).ok()?;
    let line = text.lines().rev().find(|l| l.starts_with("error: "))?;
    let mut line = line.to_string();
    if line.len() > MAX_QUOTE {
        let mut cut = MAX_QUOTE;
        while !line.is_char_boundary(cut) {
            cut -= 1;
        }
        line.truncate(cut);
        line.push('…');
    }
    Some(line)
}

impl Supervisor {
    /// Prepares the children of a run (nothing is started yet); logs and heartbeats go into
    /// `run_dir`.
    pub fn new(
        entries: Vec<ProcessEntry>,
        launch_file: &Path,
        run_dir: &Path,
        startup_timeout: Duration,
    ) -> Result<Self> {
        let exe = std::env::current_exe().context("locating the rover executable")?;
        let now = Instant::now();
        Ok(Self {
            exe,
            launch_file: launch_file.to_path_buf(),
            run_dir: run_dir.to_path_buf(),
            startup_timeout,
            env: Vec::new(),
            procs: entries
                .into_iter()
                .map(|entry| Supervised {
                    entry,
                    child: None,
                    restarts: 0,
                    restart_at: None,
                    backoff: FIRST_BACKOFF,
                    gave_up: None,
                    started: now,
                    log_offset: 0,
                    beat: None,
                    hung: None,
                })
                .collect(),
        })
    }

    /// Sets `env` for every child (the run's start, the command line).
    pub fn with_env(mut self, env: Vec<(String, String)>) -> Self {
        self.env = env;
        self
    }

    fn log_path(&self, name: Process) -> PathBuf {
        self.run_dir.join(format!("{name}.log"))
    }

    /// Starts process `i` (incarnation `restarts`) with extra environment variables.
    fn spawn(&mut self, i: usize, env: &[(String, String)]) -> Result<u32> {
        let name = self.procs[i].entry.name;
        let restarts = self.procs[i].restarts;
        let log_path = self.log_path(name);
        let log = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&log_path)
            .with_context(|| format!("opening the log of {name} in {}", self.run_dir.display()))?;
        let log_offset = log.metadata().map_or(0, |m| m.len());
        let beat_file = self.run_dir.join(format!("{name}.{restarts}.beat"));
        let heartbeat = Heartbeat::create(&beat_file)
            .with_context(|| format!("creating {}", beat_file.display()))?;
        let parent = std::process::id();
        let mut cmd = Command::new(&self.exe);
        cmd.arg("run")
            .arg(name.name())
            .arg("--launch")
            .arg(&self.launch_file)
            .env("ROVER_RESTARTS", restarts.to_string())
            .env(rover_runtime::heartbeat::PROCESS_ENV, name.name())
            .env("ROVER_PARENT_PID", parent.to_string())
            .env(HEARTBEAT_ENV, &beat_file)
            .envs(self.env.iter().chain(env).map(|(k, v)| (k, v)))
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
        let child = cmd
            .spawn()
            .with_context(|| format!("starting `rover run {name}`"))?;
        let pid = child.id();
        let now = Instant::now();
        let p = &mut self.procs[i];
        if let Some(old) = p.beat.take() {
            let _ = std::fs::remove_file(&old.file);
        }
        p.child = Some(child);
        p.started = now;
        p.log_offset = log_offset;
        p.hung = None;
        p.beat = Some(Watch {
            file: beat_file,
            heartbeat,
            count: 0,
            since: now,
            sched_at_since: super::starvation::sched(pid),
            starved_told: false,
        });
        tracing::debug!(process = %name, pid, "started");
        Ok(pid)
    }

    /// Starts every process.
    pub fn start_all(&mut self) -> Result<()> {
        for i in 0..self.procs.len() {
            self.spawn(i, &[])?;
        }
        Ok(())
    }

    /// PIDs of the running children, by name.
    pub fn pids(&self) -> Vec<(Process, u32)> {
        self.procs
            .iter()
            .filter_map(|p| p.child.as_ref().map(|c| (p.entry.name, c.id())))
            .collect()
    }

    /// Kills children that made no progress for longer than their `hang_timeout_ms` (or, before
    /// their first sign of it, than the start-up timeout), reaps exited children, and schedules
    /// and performs restarts. `before_restart` runs before a process is started again (the
    /// launcher cleans the dead node's resources there) and gives extra environment variables
    /// for the new incarnation.
    pub fn poll(
        &mut self,
        mut before_restart: impl FnMut(Process) -> Vec<(String, String)>,
    ) -> Result<Vec<Event>> {
        let mut events = Vec::new();
        for i in 0..self.procs.len() {
            let startup = self.startup_timeout;
            let log = self.log_path(self.procs[i].entry.name);
            let p = &mut self.procs[i];
            if let (Some(child), Some(w)) = (p.child.as_ref(), p.beat.as_mut())
                && p.hung.is_none()
            {
                let count = w.heartbeat.count();
                if count != w.count {
                    w.count = count;
                    w.since = Instant::now();
                    w.sched_at_since = super::starvation::sched(child.id());
                    w.starved_told = false;
                }
                let limit = if count == 0 {
                    startup
                } else {
                    Duration::from_secs_f64(p.entry.hang_timeout_ms / 1000.0)
                };
                let silent = w.since.elapsed();
                // Only the silence it could have run through counts: a child starved of CPU
                // on a busy machine is not hung.
                use super::starvation as st;
                let pid = child.id();
                let verdict = if silent > limit && !st::in_kernel_wait(pid) {
                    let accrued = w
                        .sched_at_since
                        .zip(st::sched(pid))
                        .map(|(a, b)| a.since(b));
                    st::judge(silent, limit, accrued, st::runnable(pid))
                } else {
                    st::Verdict::Alive
                };
                if let st::Verdict::Starved { ran } = verdict
                    && !w.starved_told
                {
                    w.starved_told = true;
                    events.push(Event::Starved {
                        name: p.entry.name,
                        pid,
                        silent,
                        ran,
                    });
                }
                if let st::Verdict::Hung(why) = verdict {
                    // SAFETY: signalling a process group this launcher created.
                    unsafe { libc::kill(-(child.id() as i32), libc::SIGKILL) };
                    p.hung = Some(silent);
                    events.push(Event::Hung {
                        name: p.entry.name,
                        pid,
                        silent,
                        why,
                    });
                }
            }
            if let Some(child) = p.child.as_mut()
                && let Some(status) = child.try_wait()?
            {
                p.child = None;
                let wanted = match p.entry.restart {
                    RestartPolicy::Never => false,
                    RestartPolicy::OnFailure => !status.success() || p.hung.is_some(),
                    RestartPolicy::Always => true,
                };
                let will_restart = wanted && p.restarts < p.entry.max_restarts;
                let mut how = match p.hung {
                    Some(d) => format!(
                        "no progress for {} ms (hang_timeout_ms {}): killed",
                        d.as_millis(),
                        p.entry.hang_timeout_ms
                    ),
                    None => describe(status),
                };
                if let Some(e) = last_error(&log, p.log_offset) {
                    how = format!("{how}: {e}");
                }
                if will_restart {
                    p.backoff = next_backoff(p.backoff, p.started.elapsed(), p.restarts);
                    p.restart_at = Some(Instant::now() + p.backoff);
                } else {
                    let why = match p.entry.restart {
                        RestartPolicy::Never => "restart = \"never\"".to_string(),
                        _ if wanted => format!("out of restarts ({})", p.entry.max_restarts),
                        _ => "it exited cleanly and restart = \"on-failure\"".to_string(),
                    };
                    p.gave_up = Some(format!("{how}; {why}"));
                }
                events.push(Event::Exited {
                    name: p.entry.name,
                    status: how,
                    will_restart,
                });
            }
            let due = self.procs[i]
                .restart_at
                .is_some_and(|t| Instant::now() >= t);
            if due {
                let name = self.procs[i].entry.name;
                let env = before_restart(name);
                self.procs[i].restarts += 1;
                self.procs[i].restart_at = None;
                let pid = self.spawn(i, &env)?;
                events.push(Event::Restarted {
                    name,
                    pid,
                    count: self.procs[i].restarts,
                });
            }
        }
        Ok(events)
    }

    /// Whether the process is running.
    pub fn running(&self, name: Process) -> bool {
        self.procs
            .iter()
            .any(|p| p.entry.name == name && p.child.is_some())
    }

    /// Total restarts of all processes.
    pub fn total_restarts(&self) -> u32 {
        self.procs.iter().map(|p| p.restarts).sum()
    }

    /// The first required process that is gone for good, with why.
    pub fn required_gone(&self) -> Option<(Process, &str)> {
        self.procs
            .iter()
            .filter(|p| p.entry.required)
            .find_map(|p| Some((p.entry.name, p.gave_up.as_deref()?)))
    }

    fn signal(&self, names: &[Process], sig: libc::c_int) {
        for p in &self.procs {
            if let Some(c) = p.child.as_ref()
                && names.contains(&p.entry.name)
            {
                // SAFETY: signalling a process group this launcher created.
                unsafe { libc::kill(-(c.id() as i32), sig) };
            }
        }
    }

    /// Pauses the named processes (SIGSTOP) without ending them: their published samples stay
    /// readable, which they would not once the process exits.
    pub fn pause(&self, names: &[Process]) {
        self.signal(names, libc::SIGSTOP);
    }

    /// Stops the named processes: SIGTERM (and SIGCONT, for a paused one) to each process group,
    /// SIGKILL after `grace`. Returns those that did not end cleanly (crashed, killed, or
    /// killed for not stopping), with how they ended.
    pub fn stop(&mut self, names: &[Process], grace: Duration) -> Vec<(Process, String)> {
        let mut unclean = Vec::new();
        for p in self.procs.iter_mut() {
            if names.contains(&p.entry.name) {
                p.restart_at = None;
            }
        }
        self.signal(names, libc::SIGTERM);
        self.signal(names, libc::SIGCONT);
        let deadline = Instant::now() + grace;
        loop {
            let mut alive = false;
            for p in self.procs.iter_mut() {
                if !names.contains(&p.entry.name) {
                    continue;
                }
                if let Some(c) = p.child.as_mut() {
                    match c.try_wait() {
                        Ok(Some(status)) => {
                            if !status.success() {
                                unclean.push((p.entry.name, status.to_string()));
                            }
                            p.child = None;
                        }
                        Err(_) => p.child = None,
                        Ok(None) => alive = true,
                    }
                }
            }
            if !alive {
                return unclean;
            }
            if Instant::now() >= deadline {
                break;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        for p in self.procs.iter_mut() {
            if !names.contains(&p.entry.name) {
                continue;
            }
            if let Some(mut c) = p.child.take() {
                tracing::warn!(process = %p.entry.name, "did not stop within {grace:?}: SIGKILL");
                // SAFETY: as above.
                unsafe { libc::kill(-(c.id() as i32), libc::SIGKILL) };
                let _ = c.wait();
                unclean.push((
                    p.entry.name,
                    format!("did not stop within {grace:?}: killed"),
                ));
            }
        }
        unclean
    }

    /// Stops every process without losing what the recorder has not read yet: the clock
    /// (simulator and sensor) is paused first, so nothing new is published, then the chain is
    /// given `drain` to answer the last tick, then the recorder is stopped (it drains its
    /// buffers while every publisher is still alive: a publisher that exits takes its unread
    /// samples with it), then everything else.
    pub fn stop_all(&mut self, drain: Duration, grace: Duration) -> Vec<(Process, String)> {
        self.pause(&[Process::Simulator, Process::Sensor]);
        std::thread::sleep(drain);
        let mut unclean = self.stop(&[Process::Recorder], grace);
        let others: Vec<Process> = self
            .procs
            .iter()
            .map(|p| p.entry.name)
            .filter(|&n| n != Process::Recorder)
            .collect();
        unclean.extend(self.stop(&others, grace));
        for p in &mut self.procs {
            if let Some(w) = p.beat.take() {
                let _ = std::fs::remove_file(&w.file);
            }
        }
        unclean
    }
}

impl Drop for Supervisor {
    fn drop(&mut self) {
        let _ = self.stop_all(Duration::ZERO, Duration::from_secs(2));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_backoff_doubles_only_in_a_crash_loop() {
        let quick = Duration::from_millis(300);
        let long = Duration::from_secs(5);
        assert_eq!(next_backoff(FIRST_BACKOFF, quick, 0), FIRST_BACKOFF);
        let mut b = FIRST_BACKOFF;
        for n in 1..10 {
            b = next_backoff(b, quick, n);
        }
        assert_eq!(b, MAX_BACKOFF);
        assert_eq!(next_backoff(b, long, 10), FIRST_BACKOFF);
        assert_eq!(next_backoff(FIRST_BACKOFF, quick, 1), 2 * FIRST_BACKOFF);
    }

    #[test]
    fn a_childs_own_error_line_is_found_after_its_incarnations_offset() {
        let dir = tempfile::tempdir().unwrap();
        let log = dir.path().join("x.log");
        std::fs::write(&log, "error: old incarnation\n").unwrap();
        let offset = std::fs::metadata(&log).unwrap().len();
        assert_eq!(last_error(&log, offset), None);
        let mut text = std::fs::read_to_string(&log).unwrap();
        text.push_str("WARN something\nerror: process simulator: terrain.file `t.csv`: bad\n");
        std::fs::write(&log, text).unwrap();
        assert_eq!(
            last_error(&log, offset).as_deref(),
            Some("error: process simulator: terrain.file `t.csv`: bad")
        );
    }
}
