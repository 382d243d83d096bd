//! When the real-time driver next wakes without a command: the next command is due one period
//! after the last, so the driver waits until half a period past that (jitter in the chain then
//! never looks like a missing command), but never past the moment the held command goes stale,
//! where the safe state must engage.

/// Nanoseconds from `since_ns` (time since the last command arrived) until the driver should wake
/// if no command comes: the next of 1.5, 2.5, … periods after it, or the held command's deadline
/// (`deadline_periods` after it) if that comes first. With no command yet, one period.
pub fn wait_for_command_ns(since_ns: Option<u64>, period_ns: u64, deadline_periods: u64) -> u64 {
    let period = period_ns.max(1);
    let Some(since) = since_ns else {
        return period;
    };
    let half = period / 2;
    let mut due = (since / period).max(1) * period + half;
    if due <= since {
        due += period;
    }
    let stale = deadline_periods.max(1) * period;
    let until = if since < stale { due.min(stale) } else { due };
    until - since
}

#[cfg(test)]
mod tests {
    use super::*;

    const P: u64 = 10_000_000;

    #[test]
    fn a_late_command_has_half_a_period_and_the_deadline_is_kept() {
        // Just after a command: wait until 1.5 periods after it.
        assert_eq!(
            wait_for_command_ns(Some(100_000), P, 2),
            3 * P / 2 - 100_000
        );
        // Woken at 1.5 periods without one: next wake at the deadline, 2 periods after it.
        assert_eq!(wait_for_command_ns(Some(3 * P / 2), P, 2), P / 2);
        // Past the deadline: every period, half a period off the expected arrivals.
        assert_eq!(wait_for_command_ns(Some(2 * P), P, 2), P / 2);
        assert_eq!(wait_for_command_ns(Some(5 * P / 2), P, 2), P);
        // A deadline of one period comes before the half-period slack.
        assert_eq!(wait_for_command_ns(Some(0), P, 1), P);
        assert_eq!(wait_for_command_ns(None, P, 2), P);
    }
}
