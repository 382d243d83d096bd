//! How long a silent child could have run: wall time minus the time it waited on a run queue.
//!
//! A child that beats no heartbeat for its `hang_timeout_ms` is hung (stopped, deadlocked or
//! spinning), but on a busy machine a healthy one can be runnable and not scheduled for that
//! long. The kernel counts each thread's time on a CPU and its run-queue wait
//! (`/proc/PID/task/TID/schedstat`, its first and second fields, ns); silence minus that wait is
//! silence the child itself is answerable for. The kernel adds a wait when it ends, so a thread
//! still queued holds a spell not counted yet: a child with a runnable thread that has had
//! little CPU since its last beat is starved, not hung, however long its silence. A stopped or
//! deadlocked child neither runs nor waits: its silence counts in full. A spinning one runs:
//! once it has had a share of CPU without a beat, it is killed, on a loaded machine only
//! later. A child with a thread in uninterruptible sleep (`D`: waiting on the disk, e.g. a
//! recorder's write on a machine busy with I/O) waits on the kernel: it is not killed while it
//! does (a SIGKILL would not act before the kernel returns either).

use std::time::Duration;

/// A process's scheduling so far, summed over its threads (ns).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Sched {
    /// Time on a CPU.
    pub cpu_ns: u64,
    /// Time runnable on a run queue, not scheduled (spells that have ended).
    pub wait_ns: u64,
}

impl Sched {
    /// What accrued between `self` and the later reading `now`.
    pub fn since(self, now: Sched) -> Sched {
        Sched {
            cpu_ns: now.cpu_ns.saturating_sub(self.cpu_ns),
            wait_ns: now.wait_ns.saturating_sub(self.wait_ns),
        }
    }
}

/// Process `pid`'s scheduling, `None` where the kernel does not say (no /proc, no schedstat).
pub fn sched(pid: u32) -> Option<Sched> {
    let tasks = std::fs::read_dir(format!("/proc/{pid}/task")).ok()?;
    let mut sum = Sched::default();
    let mut any = false;
    for t in tasks.flatten() {
        let Ok(text) = std::fs::read_to_string(t.path().join("schedstat")) else {
            continue;
        };
        let mut f = text.split_whitespace().map(|f| f.parse::<u64>().ok());
        if let (Some(Some(cpu)), Some(Some(wait))) = (f.next(), f.next()) {
            sum.cpu_ns = sum.cpu_ns.saturating_add(cpu);
            sum.wait_ns = sum.wait_ns.saturating_add(wait);
            any = true;
        }
    }
    any.then_some(sum)
}

/// Whether a thread of process `pid` is runnable (`R`: on a CPU or queued for one).
pub fn runnable(pid: u32) -> bool {
    any_thread_in(pid, 'R')
}

/// Whether a thread of process `pid` is in uninterruptible sleep (`D` in
/// `/proc/PID/task/TID/stat`); false where the kernel does not say.
pub fn in_kernel_wait(pid: u32) -> bool {
    any_thread_in(pid, 'D')
}

fn any_thread_in(pid: u32, state: char) -> bool {
    let Ok(tasks) = std::fs::read_dir(format!("/proc/{pid}/task")) else {
        return false;
    };
    tasks.flatten().any(|t| {
        std::fs::read_to_string(t.path().join("stat"))
            .is_ok_and(|text| thread_state(&text) == Some(state))
    })
}

/// The state letter of a `/proc/.../stat` line: the field after the command name, which is in
/// parentheses and may itself hold spaces and parentheses.
fn thread_state(stat: &str) -> Option<char> {
    let rest = &stat[stat.rfind(')')? + 1..];
    rest.split_whitespace().next()?.chars().next()
}

/// The silence a child is answerable for: `silent` less the run-queue wait it accrued since its
/// last beat (`waited_ns`, 0 when unknown), never below zero.
fn own_silence(silent: Duration, waited_ns: u64) -> Duration {
    silent.saturating_sub(Duration::from_nanos(waited_ns))
}

/// What a child's silence means.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Verdict {
    /// Within its limit once the time it waited for a CPU is taken off.
    Alive,
    /// Runnable, with little CPU since its last beat: the scheduler, not the child, holds it.
    Starved {
        /// Its time on a CPU since the beat.
        ran: Duration,
    },
    /// Hung: why.
    Hung(String),
}

/// Judges a child silent for `silent` against its `limit`. `accrued` is its scheduling since its
/// last beat (`None`: unknown, then only the silence decides), `runnable` whether a thread of it
/// is queued or running now. Starved is runnable with less than a quarter of `limit` on a CPU
/// since the beat.
pub fn judge(silent: Duration, limit: Duration, accrued: Option<Sched>, runnable: bool) -> Verdict {
    let Some(a) = accrued else {
        return if silent > limit {
            Verdict::Hung("no progress (the kernel gives no scheduling statistics)".into())
        } else {
            Verdict::Alive
        };
    };
    if own_silence(silent, a.wait_ns) <= limit {
        return Verdict::Alive;
    }
    let ran = Duration::from_nanos(a.cpu_ns);
    if !runnable {
        Verdict::Hung("stopped or blocked: no thread of it runnable".into())
    } else if ran >= limit / 4 {
        Verdict::Hung(format!(
            "spinning: {} ms on a CPU without progress",
            ran.as_millis()
        ))
    } else {
        Verdict::Starved { ran }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn time_spent_waiting_for_a_cpu_does_not_count_as_silence() {
        let s = Duration::from_millis(1500);
        // Stopped or deadlocked: no run-queue wait, all of the silence counts.
        assert_eq!(own_silence(s, 0), s);
        // Runnable for 1.2 s of the 1.5 s and not scheduled: 0.3 s of its own.
        assert_eq!(own_silence(s, 1_200_000_000), Duration::from_millis(300));
        // More wait than wall time (threads summed): none of it is its own.
        assert_eq!(own_silence(s, 4_000_000_000), Duration::ZERO);
    }

    #[test]
    fn a_silent_child_is_hung_when_stopped_blocked_or_spinning_not_when_starved() {
        let limit = Duration::from_millis(1000);
        let silent = Duration::from_millis(1500);
        let s = |cpu_ms: u64, wait_ms: u64| {
            Some(Sched {
                cpu_ns: cpu_ms * 1_000_000,
                wait_ns: wait_ms * 1_000_000,
            })
        };
        let hung = |v: Verdict, why: &str| matches!(v, Verdict::Hung(w) if w.contains(why));
        // Stopped or deadlocked: neither ran nor waited.
        assert!(hung(
            judge(silent, limit, s(0, 0), false),
            "stopped or blocked"
        ));
        // Spinning: on a CPU for most of the silence.
        assert!(hung(
            judge(silent, limit, s(1400, 0), true),
            "spinning: 1400 ms"
        ));
        // Spinning on a busy machine: a share of the CPU, the rest queued.
        assert!(hung(judge(silent, limit, s(300, 100), true), "spinning"));
        // Starved: queued now, a few ms of CPU, its current spell not counted yet.
        assert_eq!(
            judge(silent, limit, s(7, 200), true),
            Verdict::Starved {
                ran: Duration::from_millis(7)
            }
        );
        // Waited for most of the silence: within its limit.
        assert_eq!(judge(silent, limit, s(5, 1200), false), Verdict::Alive);
        // Within its limit anyway.
        let short = Duration::from_millis(900);
        assert_eq!(judge(short, limit, s(0, 0), false), Verdict::Alive);
        // The kernel does not say: the silence decides.
        assert!(hung(judge(silent, limit, None, true), "no progress"));
        assert_eq!(judge(short, limit, None, true), Verdict::Alive);
    }

    #[test]
    fn this_process_has_run_and_is_runnable() {
        let me = sched(std::process::id()).expect("schedstat");
        assert!(me.cpu_ns > 0);
        assert!(runnable(std::process::id()));
    }

    #[test]
    fn the_state_is_read_after_the_command_name() {
        assert_eq!(thread_state("12 (rover) S 1 12 12 0"), Some('S'));
        assert_eq!(thread_state("12 (a (b) c) D 1 12"), Some('D'));
        assert_eq!(thread_state("garbage"), None);
        // This thread is running while it reads its own state.
        let me = std::fs::read_to_string("/proc/thread-self/stat").unwrap();
        assert_eq!(thread_state(&me), Some('R'));
    }
}
