//! Monotonic time and an absolute-deadline metronome.

use crate::heartbeat::BEAT_SLICE;
use std::time::Duration;

/// Monotonic clock in nanoseconds (CLOCK_MONOTONIC, shared by all processes of the machine).
pub fn monotonic_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: ts is a valid out-pointer.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// Fixed-rate clock: sleeps to absolute deadlines (next += period), so jitter never accumulates;
/// a period woken too late for is skipped and counted, never bursted.
#[derive(Debug)]
pub struct Metronome {
    period_ns: u64,
    next_ns: u64,
    missed: u64,
}

impl Metronome {
    /// Starts a metronome whose first tick is one period from now. Sets a 1 ns timer slack for
    /// this thread, which brings wake-up lateness from ~50 µs down to a few µs.
    pub fn new(period: Duration) -> Self {
        // SAFETY: prctl with integer arguments.
        unsafe { libc::prctl(libc::PR_SET_TIMERSLACK, 1 as libc::c_ulong, 0, 0, 0) };
        let period_ns = period.as_nanos().max(1) as u64;
        Self {
            period_ns,
            next_ns: monotonic_ns() + period_ns,
            missed: 0,
        }
    }

    /// Sleeps until the next deadline and returns its lateness in ns. Returns early (None) when a
    /// signal interrupts the sleep. Beats the process's heartbeat ([`crate::heartbeat`]) at
    /// least every [`BEAT_SLICE`] while it sleeps.
    pub fn wait(&mut self) -> Option<u64> {
        loop {
            crate::heartbeat::beat();
            crate::ipc::refresh_outputs();
            let slice_end = monotonic_ns().saturating_add(BEAT_SLICE.as_nanos() as u64);
            let until = self.next_ns.min(slice_end);
            let ts = libc::timespec {
                tv_sec: (until / 1_000_000_000) as libc::time_t,
                tv_nsec: (until % 1_000_000_000) as libc::c_long,
            };
            // SAFETY: ts is valid; the remaining-time pointer may be null with TIMER_ABSTIME.
            let rc = unsafe {
                libc::clock_nanosleep(
                    libc::CLOCK_MONOTONIC,
                    libc::TIMER_ABSTIME,
                    &ts,
                    std::ptr::null_mut(),
                )
            };
            if rc == libc::EINTR {
                return None;
            }
            if until == self.next_ns {
                break;
            }
        }
        let now = monotonic_ns();
        let late = now.saturating_sub(self.next_ns);
        self.next_ns += self.period_ns;
        if now > self.next_ns {
            let skip = (now - self.next_ns) / self.period_ns + 1;
            self.missed += skip;
            self.next_ns += skip * self.period_ns;
        }
        Some(late)
    }

    /// Periods skipped because the process woke too late.
    pub fn missed(&self) -> u64 {
        self.missed
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn monotonic_clock_never_goes_back() {
        let a = monotonic_ns();
        let b = monotonic_ns();
        assert!(b >= a);
    }

    #[test]
    fn metronome_deadlines_advance_by_whole_periods() {
        let mut m = Metronome::new(Duration::from_millis(2));
        let start = m.next_ns;
        for _ in 0..3 {
            m.wait();
        }
        assert_eq!((m.next_ns - start) % m.period_ns, 0);
        assert!(m.next_ns - start >= 3 * m.period_ns);
    }
}
