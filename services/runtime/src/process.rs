//! Process identity and the parent-death guard.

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
