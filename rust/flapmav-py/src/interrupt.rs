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
use std::sync::{Mutex, PoisonError};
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
    // (Taken by whichever thread runs it: the worker, or this one if none starts.)
    let work = Mutex::new(Some(work));
    let run = || {
        let w = work.lock().unwrap_or_else(PoisonError::into_inner).take();
        w.map(|w| guarded(|| w(&cancel)))
    };
    let joined = py.detach(|| {
        std::thread::scope(|s| {
            let (done, finished) = sync_channel::<()>(1);
            let run = &run;
            let spawned = std::thread::Builder::new().spawn_scoped(s, move || {
                let out = run();
                // (The receiver outlives the worker: the caller waits for it.)
                let _ = done.send(());
                out
            });
            let Ok(worker) = spawned else {
                // No thread to be had: the work runs here, without interruption.
                return Ok(run());
            };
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
        Ok(Some(out)) => out,
        // (`guarded` catches the work's panics; only a failure to run it gets here.)
        Ok(None) | Err(_) => Err(error(
            Kind::Internal,
            "internal error in the simulator (please report): the worker thread failed",
        )),
    }
}
