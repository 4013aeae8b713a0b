//! Long calls with the interpreter lock released, watched for Ctrl-C.
//!
//! The work runs on a scoped thread; the calling thread sleeps without the lock and, every
//! [`POLL_INTERVAL`], takes it to look for signals and call the caller's `poll` (a progress
//! callback). On Ctrl-C, or an exception from `poll`, it sets the work's cancellation flag,
//! waits for the work to stop (it reads the flag every few ms) and returns the Python error.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Condvar, Mutex};
use std::time::Duration;

use pyo3::prelude::*;

use super::errors;

/// How often the calling thread looks for Ctrl-C and calls `poll`.
pub const POLL_INTERVAL: Duration = Duration::from_millis(100);

/// Runs `work(cancel)` on a scoped thread while this thread watches for signals and calls
/// `poll` about every [`POLL_INTERVAL`]; a panic in `work` becomes `MmacError`.
pub fn watched<T: Send>(
    py: Python<'_>,
    work: impl FnOnce(&AtomicBool) -> T + Send,
    mut poll: impl FnMut() -> PyResult<()>,
) -> PyResult<T> {
    let cancel = AtomicBool::new(false);
    // The worker says when it is done, so a short call returns at once rather than at the
    // next poll. (A poisoned lock cannot happen: nothing panics while holding it.)
    let done = (Mutex::new(false), Condvar::new());
    std::thread::scope(|scope| {
        let worker = scope.spawn(|| {
            let outcome = errors::catch_panic(|| work(&cancel));
            let (flag, signal) = &done;
            *flag.lock().unwrap_or_else(|poisoned| poisoned.into_inner()) = true;
            signal.notify_one();
            outcome
        });
        let finished = || {
            py.detach(|| {
                let (flag, signal) = &done;
                let guard = flag.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
                let (guard, _) = signal
                    .wait_timeout_while(guard, POLL_INTERVAL, |finished| !*finished)
                    .unwrap_or_else(|poisoned| poisoned.into_inner());
                *guard
            })
        };
        let mut interrupted = None;
        while !finished() {
            if let Err(error) = py.check_signals().and_then(|()| poll()) {
                cancel.store(true, Ordering::Relaxed);
                interrupted = Some(error);
                break;
            }
        }
        // The work stops within a few ms of `cancel`; wait without the lock.
        let outcome = py.detach(|| worker.join());
        if let Some(error) = interrupted {
            return Err(error);
        }
        outcome
            .map_err(|_| errors::internal_error(py, "worker thread panicked"))?
            .map_err(|message| errors::internal_error(py, &message))
    })
}
