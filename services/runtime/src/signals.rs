//! SIGINT/SIGTERM as a termination request: a flag every loop checks, and interrupted waits.

use std::sync::atomic::{AtomicBool, Ordering};

static TERMINATE: AtomicBool = AtomicBool::new(false);

extern "C" fn on_signal(_: libc::c_int) {
    TERMINATE.store(true, Ordering::SeqCst);
}

/// Installs handlers for SIGINT and SIGTERM that set the termination flag. Installed without
/// `SA_RESTART`, so a blocking wait returns early and the loop sees the request.
pub fn install_termination_handler() {
    // SAFETY: the handler only stores to an atomic, which is async-signal-safe; the sigaction
    // struct is fully initialised before use.
    unsafe {
        let mut action: libc::sigaction = std::mem::zeroed();
        action.sa_sigaction = on_signal as *const () as usize;
        libc::sigemptyset(&mut action.sa_mask);
        action.sa_flags = 0;
        libc::sigaction(libc::SIGINT, &action, std::ptr::null_mut());
        libc::sigaction(libc::SIGTERM, &action, std::ptr::null_mut());
    }
}

/// Whether SIGINT or SIGTERM has arrived (or [`request_termination`] was called).
pub fn terminating() -> bool {
    TERMINATE.load(Ordering::SeqCst)
}

/// Asks the current process's loops to end, as a signal would.
pub fn request_termination() {
    TERMINATE.store(true, Ordering::SeqCst);
}
