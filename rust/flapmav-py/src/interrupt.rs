//! Long calls that stop at Ctrl-C.
//!
//! Python sees a signal only when the thread holding the GIL checks for it, and
//! pure-Rust work runs without the GIL. So the work runs on a scoped thread while
//! the calling thread waits for it, checking for signals every [`POLL`]; on a
//! signal it sets the work's [`Cancel`] flag, waits for it to stop (within one
//! unit of its work: a wingbeat, a controller) and raises the signal's exception
//! (`KeyboardInterrupt` for Ctrl-C). Spawning the thread costs ~20–50 µs, so
//! callers use this only for work that may take long.

use std::sync::mpsc::{RecvTimeoutError, sync_channel};
use std::time::Duration;

use flapmav_core::cancel::Cancel;
use pyo3::prelude::*;

use crate::errors::{Kind, error, guarded};

/// How often the caller checks for signals while the work runs.
pub const POLL: Duration = Duration::from_millis(20);

/// Run `work` without the GIL, stopping it at a signal (see the module doc).
pub fn interruptible<T: Send>(
    py: Python<'_>,
    work: impl FnOnce(&Cancel) -> T + Send,
) -> PyResult<T> {
    let cancel = Cancel::new();
    let mut signal: Option<PyErr> = None;
    let joined = py.detach(|| {
        std::thread::scope(|s| {
            let (done, finished) = sync_channel::<()>(1);
            let flag = &cancel;
            let worker = s.spawn(move || {
                let out = guarded(|| work(flag));
                // (The receiver outlives the worker: the caller waits for it.)
                let _ = done.send(());
                out
            });
            while let Err(RecvTimeoutError::Timeout) = finished.recv_timeout(POLL) {
                if signal.is_none() {
                    if let Err(e) = Python::attach(|py| py.check_signals()) {
                        signal = Some(e);
                        cancel.set();
                    }
                }
            }
            worker.join()
        })
    });
    if let Some(e) = signal {
        return Err(e);
    }
    match joined {
        Ok(out) => out,
        // (`guarded` catches the work's panics; only a failure to run it gets here.)
        Err(_) => Err(error(
            Kind::Internal,
            "internal error in the simulator (please report): the worker thread failed",
        )),
    }
}
