//! One run of a campaign: start `rover launch`, inject its planned faults into the running
//! stack by PID, wait for its end.
//!
//! Faults are spaced by the distance the rover has driven, not by time: distance grows only
//! while the stack is healthy and driving, so every fault meets a recovered stack, in lockstep
//! (twenty times real time) as in real time. Before each fault the injector also waits until
//! every process of the run is alive and the motor driver is armed. Once the last fault is over
//! and the rover has driven on, the injector ends the run as a user's Ctrl-C would (SIGINT to
//! the launcher): a run's own end would come at a distance no plan can foresee, since the rover
//! drives on at full speed while the recorder or the optimiser is stopped.

use super::plan::{Fault, Kind, RunPlan};
use anyhow::{Context, Result, bail};
use rover_runtime::{Input, Runtime, monotonic_ns};
use serde_json::Value;
use shm_types::{DriverState, HW_MOTORS, HwMotors, SIM_TRUTH, SimTruth};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// Distance driven between two faults (m): 1.5 s at the default 0.1 m/s.
pub const SPACING_M: f64 = 0.15;
/// How long the stack may take to be healthy again before the next fault.
const RECOVERY: Duration = Duration::from_secs(60);
/// Wall time between two faults of one process, at least: more than the launcher's crash-loop
/// window (a process that dies within 1 s of its start restarts after a doubled backoff), so
/// that a lockstep run, twenty times faster than real time, does not make one fault's restart
/// look like a crash loop to the next. Faults of other processes need not wait for it.
const MIN_WALL_GAP: Duration = Duration::from_millis(1200);

/// A fault as it was injected.
#[derive(Debug, Clone)]
pub struct Injected {
    /// The planned fault.
    pub fault: Fault,
    /// Its processes' PIDs.
    pub pids: Vec<u32>,
    /// The simulator's tick when it was injected.
    pub tick: u64,
    /// Monotonic time of the first signal (ns).
    pub at_ns: u64,
    /// Monotonic time the fault ended (ns): the kill itself, or the SIGCONT of a stop (or when
    /// the stopped process was found gone: the launcher killed it as hung).
    pub end_ns: u64,
}

/// What one run left for the checks.
#[derive(Debug)]
pub struct RunResult {
    /// Its directory: trace, summary, logs.
    pub dir: PathBuf,
    /// Its service prefix.
    pub prefix: String,
    /// The faults injected.
    pub injected: Vec<Injected>,
    /// Its summary JSON (none if the launcher wrote none).
    pub summary: Option<Value>,
    /// Whether `rover launch` exited 0 (it does not once interrupted).
    pub exit_ok: bool,
    /// The simulator's last tick the injector saw before it interrupted the run.
    pub last_tick: Option<u64>,
    /// What went wrong on the injector's side (the stack not recovering, the run not ending).
    pub problems: Vec<String>,
    /// Wall time of the run (s).
    pub wall_s: f64,
}

/// The service prefix of run `index` of this campaign: unique per injector process.
pub fn run_prefix(index: usize, seed: u64) -> String {
    format!("chaos{}s{seed}r{index}", std::process::id())
}

/// The `--set` overrides a campaign adds to the user's for run `index` of `plan`.
pub fn overrides(plan: &RunPlan, index: usize, seed: u64, dir: &Path) -> Vec<String> {
    let n = plan.faults.len();
    let mode = match plan.mode {
        rover_config::TimeMode::Lockstep => "lockstep",
        rover_config::TimeMode::Realtime => "realtime",
    };
    let mut sets = vec![
        format!("stack.mode=\"{mode}\""),
        format!("stack.prefix=\"{}\"", run_prefix(index, seed)),
        format!("stack.seed={}", seed.wrapping_add(index as u64)),
        // The injector ends the run; these only bound one that goes wrong (`time_limit`).
        "stack.distance_m=0".to_string(),
        format!("stack.duration_s={}", 60.0 * n as f64 + 120.0),
        format!("recorder.path=\"{}\"", dir.join("trace.mcap").display()),
    ];
    // The restart budget must not end a run the campaign keeps killing processes of.
    for t in super::plan::targets() {
        sets.push(format!("process.{t}.max_restarts={}", 2 * n + 5));
    }
    sets
}

/// The PIDs the launcher last wrote, by name.
fn pids(dir: &Path) -> Option<serde_json::Map<String, Value>> {
    let text = std::fs::read_to_string(dir.join("logs").join("pids.json")).ok()?;
    serde_json::from_str::<Value>(&text)
        .ok()?
        .as_object()
        .cloned()
}

/// `/proc/PID/stat`'s state letter and start time, if the process exists.
fn proc_stat(pid: u32) -> Option<(char, u64)> {
    let s = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    let rest = &s[s.rfind(')')? + 2..];
    let mut f = rest.split(' ');
    let state = f.next()?.chars().next()?;
    // Fields after the command: state is field 3, start time field 22.
    let start = f.nth(18)?.parse().ok()?;
    Some((state, start))
}

fn alive(pid: u32) -> bool {
    proc_stat(pid).is_some_and(|(s, _)| s != 'Z' && s != 'X')
}

/// The running launcher and the injector's view of its stack.
struct Stack {
    child: Child,
    dir: PathBuf,
    rt: Option<(Runtime, Input<SimTruth>, Input<HwMotors>)>,
    truth: Option<SimTruth>,
    motors: Option<HwMotors>,
}

impl Stack {
    fn exited(&mut self) -> bool {
        !matches!(self.child.try_wait(), Ok(None))
    }

    /// Connects to the run once its simulator is ticking (a node on the prefix before the
    /// launcher's checks makes it refuse the prefix as taken, and an extra subscriber before
    /// the first tick could let the simulator start before the recorder listens).
    fn connect(&mut self, prefix: &str, limit: Instant) -> Result<()> {
        while self.rt.is_none() {
            if self.exited() {
                bail!("the launcher exited before its processes started");
            }
            if Instant::now() > limit {
                bail!("the run did not start");
            }
            if self
                .dir
                .join("logs")
                .join(crate::launcher::TICKING)
                .exists()
                && let Ok(rt) = Runtime::new(prefix, "chaos")
            {
                let truth = rt.reader(&SIM_TRUTH, 4)?;
                let motors = rt.reader(&HW_MOTORS, 4)?;
                self.rt = Some((rt, truth, motors));
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        Ok(())
    }

    fn look(&mut self) -> Result<()> {
        if let Some((_, truth, motors)) = &mut self.rt {
            if let Some(t) = truth.latest()? {
                self.truth = Some(t);
            }
            if let Some(m) = motors.latest()? {
                self.motors = Some(m);
            }
        }
        Ok(())
    }

    /// Every process alive and the driver armed, up to date with the simulator.
    fn healthy(&self) -> bool {
        let (Some(t), Some(m)) = (&self.truth, &self.motors) else {
            return false;
        };
        let all_alive = pids(&self.dir).is_some_and(|p| {
            p.len() == 7
                && p.values()
                    .all(|v| v.as_u64().is_some_and(|pid| alive(pid as u32)))
        });
        all_alive && m.state == DriverState::Armed && m.header.tick + 5 >= t.header.tick
    }
}

/// Runs one planned run: `launch` is the `rover launch` command line up to its `--set`s
/// (launch file and the user's overrides), `sets` this run's own ([`overrides`]), `prefix` its
/// service prefix ([`run_prefix`]).
pub fn run_one(
    launch: &[String],
    sets: &[String],
    prefix: &str,
    plan: &RunPlan,
    dir: &Path,
) -> Result<RunResult> {
    let _ = std::fs::remove_dir_all(dir);
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let prefix = prefix.to_string();
    let exe = std::env::current_exe().context("locating the rover executable")?;
    let mut cmd = Command::new(exe);
    cmd.arg("launch")
        .args(launch)
        .arg("--quiet")
        .arg("--run-dir")
        .arg(dir.join("logs"))
        .arg("--summary-json")
        .arg(dir.join("summary.json"));
    for s in sets {
        cmd.arg("--set").arg(s);
    }
    let out = std::fs::File::create(dir.join("launch.out"))?;
    let err = std::fs::File::create(dir.join("launch.err"))?;
    cmd.stdin(Stdio::null()).stdout(out).stderr(err);
    let started = Instant::now();
    let mut stack = Stack {
        child: cmd.spawn().context("starting rover launch")?,
        dir: dir.to_path_buf(),
        rt: None,
        truth: None,
        motors: None,
    };
    let mut problems = Vec::new();
    let mut injected = Vec::new();
    if let Err(e) = stack.connect(&prefix, started + Duration::from_secs(60)) {
        problems.push(format!("{e:#}"));
    }
    // Each fault waits for the rover to have driven SPACING_M since the one before, and for
    // MIN_WALL_GAP to have passed since the last fault of each of its processes.
    let mut at_distance = 0.5 * SPACING_M;
    let mut not_before: std::collections::BTreeMap<&str, Instant> = Default::default();
    for (i, fault) in plan.faults.iter().enumerate() {
        if stack.rt.is_none() {
            break;
        }
        let waiting = Instant::now();
        loop {
            stack.look()?;
            let now = Instant::now();
            let far = stack.truth.is_some_and(|t| t.distance_m >= at_distance)
                && fault
                    .targets
                    .iter()
                    .all(|t| not_before.get(t).is_none_or(|&at| now >= at));
            if far && stack.healthy() {
                break;
            }
            if stack.exited() {
                problems.push(format!(
                    "the run ended before fault {i} ({} of {})",
                    fault.kind.name(),
                    fault.targets.join(" and ")
                ));
                break;
            }
            if waiting.elapsed() > RECOVERY {
                problems.push(format!(
                    "the stack was not healthy (every process alive, the driver armed) within \
                     {} s before fault {i}",
                    RECOVERY.as_secs()
                ));
                break;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        if !problems.is_empty() {
            break;
        }
        at_distance = stack.truth.map_or(0.0, |t| t.distance_m) + SPACING_M;
        injected.push(inject(&mut stack, fault)?);
        for t in &fault.targets {
            not_before.insert(t, Instant::now() + MIN_WALL_GAP);
        }
    }
    // Drive on once more, then end the run as Ctrl-C would.
    let end_at = at_distance;
    let waiting = Instant::now();
    while problems.is_empty() && !stack.exited() {
        stack.look()?;
        if stack.truth.is_some_and(|t| t.distance_m >= end_at) && stack.healthy() {
            break;
        }
        if waiting.elapsed() > RECOVERY {
            problems.push(format!(
                "the stack was not healthy within {} s after the last fault",
                RECOVERY.as_secs()
            ));
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    let last_tick = stack.truth.map(|t| t.header.tick);
    // Leave the run's resources to the launcher's clean-up.
    stack.rt = None;
    // SAFETY: the launcher this process started.
    unsafe { libc::kill(stack.child.id() as i32, libc::SIGINT) };
    let limit = started + Duration::from_secs(600 + 20 * plan.faults.len() as u64);
    while !stack.exited() {
        if Instant::now() > limit {
            problems.push("the run did not end: interrupted".into());
            // SAFETY: the launcher this process started.
            unsafe { libc::kill(stack.child.id() as i32, libc::SIGINT) };
            std::thread::sleep(Duration::from_secs(10));
            let _ = stack.child.kill();
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let exit_ok = stack.child.wait().is_ok_and(|s| s.success());
    let summary = std::fs::read_to_string(dir.join("summary.json"))
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok());
    Ok(RunResult {
        dir: dir.to_path_buf(),
        prefix,
        injected,
        summary,
        exit_ok,
        last_tick,
        problems,
        wall_s: started.elapsed().as_secs_f64(),
    })
}

/// Injects one fault now.
fn inject(stack: &mut Stack, fault: &Fault) -> Result<Injected> {
    let table = pids(&stack.dir).unwrap_or_default();
    let pids: Vec<u32> = fault
        .targets
        .iter()
        .map(|t| table.get(*t).and_then(Value::as_u64).unwrap_or(0) as u32)
        .collect();
    let tick = stack.truth.map_or(0, |t| t.header.tick);
    let at_ns = monotonic_ns();
    let signal = |pid: u32, sig: libc::c_int| {
        if pid > 0 {
            // SAFETY: a process of the run this injector started (from its launcher's PIDs).
            unsafe { libc::kill(pid as i32, sig) };
        }
    };
    let end_ns = match &fault.kind {
        Kind::Kill | Kind::KillPair => {
            for &p in &pids {
                signal(p, libc::SIGKILL);
            }
            // The stack is not healthy again before the victims are gone.
            let limit = Instant::now() + Duration::from_secs(5);
            while pids.iter().any(|&p| alive(p)) && Instant::now() < limit {
                std::thread::sleep(Duration::from_millis(1));
            }
            at_ns
        }
        Kind::Stop(d) => {
            let pid = pids[0];
            let born = proc_stat(pid).map(|(_, s)| s);
            signal(pid, libc::SIGSTOP);
            let until = Instant::now() + *d;
            let mut gone_at = None;
            while Instant::now() < until {
                // The launcher may kill it as hung meanwhile: then there is nothing to resume.
                if gone_at.is_none() && !alive(pid) {
                    gone_at = Some(monotonic_ns());
                }
                std::thread::sleep(Duration::from_millis(5));
            }
            let same = proc_stat(pid).is_some_and(|(s, b)| Some(b) == born && s != 'Z');
            if same {
                signal(pid, libc::SIGCONT);
            }
            gone_at.unwrap_or_else(monotonic_ns)
        }
        Kind::Load(d) => {
            let _squeezed = Squeeze::apply(pids[0]);
            busy_for(*d);
            monotonic_ns()
        }
    };
    Ok(Injected {
        fault: fault.clone(),
        pids,
        tick,
        at_ns,
        end_ns,
    })
}

/// Busy loops on every core (two per core) for `d`.
fn busy_for(d: Duration) {
    let cores = std::thread::available_parallelism().map_or(2, |n| n.get());
    let until = Instant::now() + d;
    std::thread::scope(|s| {
        for _ in 0..2 * cores {
            s.spawn(move || {
                let mut x = 0u64;
                while Instant::now() < until {
                    for _ in 0..10_000 {
                        x = std::hint::black_box(
                            x.wrapping_mul(6364136223846793005).wrapping_add(1),
                        );
                    }
                }
            });
        }
    });
}

/// A process squeezed onto one core, every thread of it, and to the lowest priority where the
/// injector may raise it back (as root; an unprivileged one could lower it, never restore it);
/// dropped, each thread gets its priority and cores back.
struct Squeeze {
    threads: Vec<(libc::pid_t, libc::c_int, libc::cpu_set_t)>,
}

impl Squeeze {
    fn apply(pid: u32) -> Self {
        let mut threads = Vec::new();
        let Ok(tasks) = std::fs::read_dir(format!("/proc/{pid}/task")) else {
            return Self { threads };
        };
        // The injector's last allowed core (a cpuset need not start at 0 or be contiguous).
        let Some(&last) = rover_runtime::allowed_cpus().last() else {
            return Self { threads };
        };
        // SAFETY: geteuid has no preconditions.
        let may_renice = unsafe { libc::geteuid() } == 0;
        for tid in tasks
            .flatten()
            .filter_map(|e| e.file_name().to_str()?.parse().ok())
        {
            // SAFETY: plain syscalls on a thread of a process this injector's run started; the
            // sets are initialised before use.
            unsafe {
                *libc::__errno_location() = 0;
                let nice = libc::getpriority(libc::PRIO_PROCESS, tid as libc::id_t);
                if nice == -1 && *libc::__errno_location() != 0 {
                    continue;
                }
                let mut cpus: libc::cpu_set_t = std::mem::zeroed();
                let size = std::mem::size_of::<libc::cpu_set_t>();
                if libc::sched_getaffinity(tid, size, &mut cpus) != 0 {
                    continue;
                }
                let mut one: libc::cpu_set_t = std::mem::zeroed();
                libc::CPU_SET(last as usize, &mut one);
                if may_renice {
                    libc::setpriority(libc::PRIO_PROCESS, tid as libc::id_t, 19);
                }
                libc::sched_setaffinity(tid, size, &one);
                threads.push((tid, nice, cpus));
            }
        }
        Self { threads }
    }
}

impl Drop for Squeeze {
    fn drop(&mut self) {
        let size = std::mem::size_of::<libc::cpu_set_t>();
        for (tid, nice, cpus) in &self.threads {
            // SAFETY: as in `apply`; a thread gone meanwhile makes these fail harmlessly.
            unsafe {
                libc::setpriority(libc::PRIO_PROCESS, *tid as libc::id_t, *nice);
                libc::sched_setaffinity(*tid, size, cpus);
            }
        }
    }
}
