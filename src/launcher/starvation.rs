//! How long a silent child could have run: wall time minus the time it waited on a run queue.
//!
//! A child that beats no heartbeat for its `hang_timeout_ms` is hung (stopped, deadlocked or
//! spinning), but on a busy machine a healthy one can be runnable and not scheduled for that
//! long. The kernel counts each thread's run-queue wait (`/proc/PID/task/TID/schedstat`, its
//! second field, ns); silence minus that wait is silence the child itself is answerable for. A
//! stopped or deadlocked child does not wait on a run queue, so its silence counts in full; a
//! spinning one on a loaded machine still accrues its share and is killed, only later. A child
//! with a thread in uninterruptible sleep (`D`: waiting on the disk, e.g. a recorder's write on
//! a machine busy with I/O) waits on the kernel: it is not killed while it does (a SIGKILL
//! would not act before the kernel returns either).

use std::time::Duration;

/// Run-queue wait summed over the threads of process `pid` (ns), `None` where the kernel does
/// not say (no /proc, no schedstat).
pub fn run_queue_wait_ns(pid: u32) -> Option<u64> {
    let tasks = std::fs::read_dir(format!("/proc/{pid}/task")).ok()?;
    let mut sum = 0u64;
    let mut any = false;
    for t in tasks.flatten() {
        let Ok(text) = std::fs::read_to_string(t.path().join("schedstat")) else {
            continue;
        };
        if let Some(w) = text
            .split_whitespace()
            .nth(1)
            .and_then(|f| f.parse::<u64>().ok())
        {
            sum = sum.saturating_add(w);
            any = true;
        }
    }
    any.then_some(sum)
}

/// Whether a thread of process `pid` is in uninterruptible sleep (`D` in
/// `/proc/PID/task/TID/stat`); false where the kernel does not say.
pub fn in_kernel_wait(pid: u32) -> bool {
    let Ok(tasks) = std::fs::read_dir(format!("/proc/{pid}/task")) else {
        return false;
    };
    tasks.flatten().any(|t| {
        std::fs::read_to_string(t.path().join("stat"))
            .is_ok_and(|text| thread_state(&text) == Some('D'))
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
pub fn own_silence(silent: Duration, waited_ns: u64) -> Duration {
    silent.saturating_sub(Duration::from_nanos(waited_ns))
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
    fn the_state_is_read_after_the_command_name() {
        assert_eq!(thread_state("12 (rover) S 1 12 12 0"), Some('S'));
        assert_eq!(thread_state("12 (a (b) c) D 1 12"), Some('D'));
        assert_eq!(thread_state("garbage"), None);
        // This thread is running while it reads its own state.
        let me = std::fs::read_to_string("/proc/thread-self/stat").unwrap();
        assert_eq!(thread_state(&me), Some('R'));
    }

    #[test]
    fn this_process_has_a_run_queue_wait() {
        // Linux with schedstat (every kernel this stack runs on) reports one for a live process.
        assert!(run_queue_wait_ns(std::process::id()).is_some());
    }
}
