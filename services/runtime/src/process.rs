//! Process identity, the parent-death guard and CPU pinning.

use crate::RuntimeError;

/// Asks the kernel to send SIGTERM to this process when its parent dies, so no child of a killed
/// launcher lives on; exits at once if the parent is already gone.
pub fn die_with_parent(expected_parent: Option<u32>) {
    // SAFETY: plain prctl/getppid calls without pointers.
    unsafe {
        libc::prctl(
            libc::PR_SET_PDEATHSIG,
            libc::SIGTERM as libc::c_ulong,
            0,
            0,
            0,
        );
        if let Some(p) = expected_parent
            && libc::getppid() as u32 != p
        {
            std::process::exit(1);
        }
    }
}

/// This producer's incarnation: process id in the high 32 bits, restart count (from the
/// launcher's `ROVER_RESTARTS`) in the low 32.
pub fn incarnation() -> u64 {
    let restarts: u64 = std::env::var("ROVER_RESTARTS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(0);
    ((std::process::id() as u64) << 32) | (restarts & 0xffff_ffff)
}

/// The environment variable with which the launcher tells a restarted metronome where its
/// predecessor's tick count stood: `<tick>@<monotonic ns of that tick>`.
pub const RESUME_TICK_ENV: &str = "ROVER_RESUME_TICK";

/// The tick a metronome process starts counting from at monotonic time `now_ns`: 0 for a first
/// start, and for a restart ([`RESUME_TICK_ENV`]) the predecessor's last tick plus the periods
/// since it (at least one), so that every tick number of the run stays unique and increasing.
pub fn first_tick(period_ns: u64, now_ns: u64) -> u64 {
    let Some((tick, at)) = std::env::var(RESUME_TICK_ENV)
        .ok()
        .and_then(|v| parse_resume(&v))
    else {
        return 0;
    };
    tick + (now_ns.saturating_sub(at) / period_ns.max(1)).max(1)
}

fn parse_resume(v: &str) -> Option<(u64, u64)> {
    let (tick, at) = v.split_once('@')?;
    Some((tick.trim().parse().ok()?, at.trim().parse().ok()?))
}

/// The processes whose command line names `dir` (as a directory: with its separator, so a
/// directory `a` does not match `a_b`): what a run started under `dir` has left running.
pub fn processes_naming(dir: &std::path::Path) -> Vec<u32> {
    let needle = format!("{}/", dir.display());
    let Ok(entries) = std::fs::read_dir("/proc") else {
        return Vec::new();
    };
    entries
        .flatten()
        .filter_map(|e| {
            let pid = e.file_name().to_string_lossy().parse::<u32>().ok()?;
            let cmd = std::fs::read(e.path().join("cmdline")).ok()?;
            String::from_utf8_lossy(&cmd)
                .contains(&needle)
                .then_some(pid)
        })
        .collect()
}

/// The CPU cores the calling thread may run on now (Linux `sched_getaffinity`), ascending.
pub fn allowed_cpus() -> Vec<u32> {
    // SAFETY: the set is a plain bitmask owned here; the kernel writes at most its size.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        if libc::sched_getaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &mut set) != 0 {
            return Vec::new();
        }
        (0..libc::CPU_SETSIZE as u32)
            .filter(|&c| libc::CPU_ISSET(c as usize, &set))
            .collect()
    }
}

/// Restricts the calling thread, and the threads it starts afterwards, to the given CPU cores
/// (Linux `sched_setaffinity`; called first thing in a process, the whole process): a control
/// process then keeps its core's caches and is not preempted by the ones kept off that core.
/// The error names the cores and the cause (e.g. a core this machine does not have).
pub fn pin_to_cpus(cpus: &[u32]) -> Result<(), RuntimeError> {
    if cpus.is_empty() {
        return Ok(());
    }
    let fail = |message: String| RuntimeError::Affinity {
        cpus: cpus.to_vec(),
        message,
    };
    // SAFETY: as in `allowed_cpus`; every index is checked against the set's size first.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        for &c in cpus {
            if c as usize >= libc::CPU_SETSIZE as usize {
                return Err(fail(format!(
                    "core {c} is beyond the {} this kernel counts",
                    libc::CPU_SETSIZE
                )));
            }
            libc::CPU_SET(c as usize, &mut set);
        }
        if libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) != 0 {
            return Err(fail(format!(
                "{} (this process may use {:?})",
                std::io::Error::last_os_error(),
                allowed_cpus()
            )));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_resume_point_reads_as_tick_and_stamp() {
        assert_eq!(parse_resume("812@123456789"), Some((812, 123_456_789)));
        assert_eq!(parse_resume("812"), None);
        assert_eq!(parse_resume("x@1"), None);
    }

    #[test]
    fn pinning_to_an_allowed_core_restricts_the_process_and_a_missing_core_is_refused() {
        let before = allowed_cpus();
        assert!(!before.is_empty());
        // A thread of its own, so the other tests of this binary keep every core.
        std::thread::spawn(move || {
            pin_to_cpus(&[before[0]]).unwrap();
            assert_eq!(allowed_cpus(), vec![before[0]]);
            let err = pin_to_cpus(&[1000]).unwrap_err().to_string();
            assert!(err.contains("1000"), "{err}");
            assert_eq!(
                allowed_cpus(),
                vec![before[0]],
                "a refused pin changes nothing"
            );
        })
        .join()
        .unwrap();
    }
}
