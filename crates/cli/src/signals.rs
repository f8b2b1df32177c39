//! SIGTERM — what Slurm sends at preemption and at the time limit, and `kill`'s default —
//! as a flag that long jobs check between steps, so they checkpoint and stop cleanly instead
//! of dying mid-step. Only the commands that check it install the handler (`catch_term`);
//! every other command keeps the default (exit at once).
use std::sync::atomic::{AtomicBool, Ordering};

static TERM: AtomicBool = AtomicBool::new(false);

extern "C" fn on_term(_: libc::c_int) {
    // An atomic store is async-signal-safe.
    TERM.store(true, Ordering::SeqCst);
}

/// From now on SIGTERM sets the flag instead of ending the process.
pub fn catch_term() {
    // SAFETY: installs a handler that only stores to an atomic.
    unsafe {
        libc::signal(libc::SIGTERM, on_term as *const () as libc::sighandler_t);
    }
}

/// Whether SIGTERM has arrived since `catch_term`.
pub fn terminated() -> bool {
    TERM.load(Ordering::SeqCst)
}
