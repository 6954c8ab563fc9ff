//! Where a batch's parallel work runs: the calling thread alone, or the
//! calling thread with helper threads.
//!
//! A batch is stepped one short call at a time (one wingbeat, ~0.1–3 ms), so
//! what happens between calls matters. A thread that sleeps between calls
//! wakes up slow on this kind of VM: measured on the 2-core development
//! machine (1 024 vehicles), a one-thread rayon pool steps 15–30 % fewer
//! wingbeats per second than the calling thread itself, and two threads that
//! meet at a sleeping barrier every wingbeat lose ~13 % against free-running
//! ones, ~4 % with a spinning barrier. So for `n` threads the caller works as
//! one of them, the `n − 1` helpers take work from the other end of the list
//! (each thread tends to get the same vehicles each call, still in its cache),
//! and after a call the helpers spin for up to [`SPIN`] before they sleep
//! (the caller, too, waits for them awake). With this, `flapmav bench`'s
//! 1 024 vehicles on 2 threads went from 0.54–0.64 M to 0.80–0.84 M
//! wingbeats/s. The helpers start on the first call with work for two.
//! Which thread runs a vehicle never changes its arithmetic, so results are
//! bit-identical either way.

use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, OnceLock, PoisonError};
use std::time::{Duration, Instant};

use crate::error::{CoreError, CoreResult};

/// How long helpers stay awake after a call, waiting for the next one.
pub const SPIN: Duration = Duration::from_millis(1);

/// The threads a batch's work is spread over.
#[derive(Debug)]
pub enum Workers {
    /// One thread: the caller's.
    Caller,
    /// The caller and `threads − 1` helper threads.
    Helped {
        /// Threads per call, the caller included (2–256).
        threads: usize,
        /// The helpers, started on the first call with work for two or more
        /// (`None` if the system refused the threads: the caller works alone).
        pool: OnceLock<Option<rayon::ThreadPool>>,
        /// Counts calls; a spinning helper stops when it changes.
        calls: Arc<AtomicU64>,
    },
}

impl Workers {
    /// `Some(1)` = the calling thread, `Some(n)` = the calling thread and
    /// n − 1 helpers (n ≤ 256), `None` = one thread per core
    /// ([`std::thread::available_parallelism`]).
    pub fn new(threads: Option<usize>) -> CoreResult<Self> {
        let n = match threads {
            Some(n) => n,
            None => std::thread::available_parallelism().map_or(1, |n| n.get().min(256)),
        };
        match n {
            1 => Ok(Self::Caller),
            2..=256 => Ok(Self::Helped {
                threads: n,
                pool: OnceLock::new(),
                calls: Arc::default(),
            }),
            _ => Err(CoreError::config(
                "num_threads",
                format!("must be in [1, 256], got {n}"),
            )),
        }
    }

    /// Threads that work on a call with enough work (the caller included).
    pub fn threads(&self) -> usize {
        match self {
            Self::Caller => 1,
            Self::Helped { threads, .. } => *threads,
        }
    }

    /// `f(k, chunk)` for every chunk k of `size` items of `items` (the last
    /// may be shorter), in parallel on these workers.
    pub fn for_each_chunk<T: Send>(
        &self,
        items: &mut [T],
        size: usize,
        f: impl Fn(usize, &mut [T]) + Sync + Send,
    ) {
        match self.helpers(items.len().div_ceil(size.max(1))) {
            None => {
                for (k, c) in items.chunks_mut(size).enumerate() {
                    f(k, c);
                }
            }
            Some((pool, calls)) => {
                let chunks: Vec<Mutex<&mut [T]>> = items.chunks_mut(size).map(Mutex::new).collect();
                helped(pool, calls, chunks.len(), |k| {
                    let mut c = chunks[k].lock().unwrap_or_else(PoisonError::into_inner);
                    f(k, &mut c);
                });
            }
        }
    }

    /// `f` of every item, in order, computed in parallel on these workers.
    pub fn map<T: Sync, R: Send>(&self, items: &[T], f: impl Fn(&T) -> R + Sync + Send) -> Vec<R> {
        match self.helpers(items.len()) {
            None => items.iter().map(f).collect(),
            Some((pool, calls)) => {
                let out: Vec<Mutex<Option<R>>> = items.iter().map(|_| Mutex::new(None)).collect();
                helped(pool, calls, items.len(), |k| {
                    let r = f(&items[k]);
                    *out[k].lock().unwrap_or_else(PoisonError::into_inner) = Some(r);
                });
                out.into_iter()
                    .map(|m| {
                        let r = m.into_inner().unwrap_or_else(PoisonError::into_inner);
                        r.expect("every index was run")
                    })
                    .collect()
            }
        }
    }

    /// The helpers for a call of `jobs` jobs, or `None` if the caller works
    /// alone (one thread, or a single job: waking a helper would only cost).
    fn helpers(&self, jobs: usize) -> Option<(&rayon::ThreadPool, &Arc<AtomicU64>)> {
        match self {
            Self::Helped {
                threads,
                pool,
                calls,
            } if jobs >= 2 => {
                let pool = pool.get_or_init(|| {
                    rayon::ThreadPoolBuilder::new()
                        .num_threads(threads - 1)
                        .build()
                        .ok()
                });
                pool.as_ref().map(|p| (p, calls))
            }
            _ => None,
        }
    }
}

/// Run `job(k)` for k in 0..count: the caller takes indices from the front,
/// the pool's helpers from the back; then the helpers spin for up to [`SPIN`].
fn helped(
    pool: &rayon::ThreadPool,
    calls: &Arc<AtomicU64>,
    count: usize,
    job: impl Fn(usize) + Sync,
) {
    let call = calls.fetch_add(1, Ordering::Relaxed) + 1;
    let ends = Mutex::new((0, count));
    let claim = |front: bool| {
        let mut e = ends.lock().unwrap_or_else(PoisonError::into_inner);
        (e.0 < e.1).then(|| {
            if front {
                e.0 += 1;
                e.0 - 1
            } else {
                e.1 -= 1;
                e.1
            }
        })
    };
    let run = |front: bool| {
        while let Some(k) = claim(front) {
            job(k);
        }
    };
    let helpers = pool.current_num_threads();
    let finished = AtomicUsize::new(0);
    pool.in_place_scope(|s| {
        for _ in 0..helpers {
            s.spawn(|_| {
                // Counted even if the job panics (the scope then re-raises it).
                let _count = Finished(&finished);
                run(false);
            });
        }
        run(true);
        // Wait awake: the scope's own wait would put the caller to sleep.
        while finished.load(Ordering::Acquire) < helpers {
            pause();
        }
    });
    for _ in 0..helpers {
        let calls = Arc::clone(calls);
        pool.spawn(move || {
            let start = Instant::now();
            while calls.load(Ordering::Relaxed) == call && start.elapsed() < SPIN {
                pause();
            }
        });
    }
}

/// A short busy wait that gives the core away if another thread wants it
/// (so an oversubscribed machine loses little to the spinning).
fn pause() {
    for _ in 0..64 {
        std::hint::spin_loop();
    }
    std::thread::yield_now();
}

/// Adds one to its counter when dropped.
struct Finished<'a>(&'a AtomicUsize);

impl Drop for Finished<'_> {
    fn drop(&mut self) {
        self.0.fetch_add(1, Ordering::Release);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_kind_visits_each_chunk_once_with_its_index() {
        for threads in [None, Some(1), Some(2), Some(3)] {
            let n = threads
                .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
            let w = Workers::new(threads).expect("workers");
            assert_eq!(w.threads(), n.min(256));
            for round in 0..3 {
                let mut v: Vec<usize> = vec![0; 29 + round];
                w.for_each_chunk(&mut v, 4, |k, c| {
                    for x in c {
                        *x += 100 * k + 1;
                    }
                });
                let want: Vec<usize> = (0..29 + round).map(|i| 100 * (i / 4) + 1).collect();
                assert_eq!(v, want, "{threads:?}");
                let items: Vec<usize> = (0..17).collect();
                let squares: Vec<usize> = items.iter().map(|x| x * x).collect();
                assert_eq!(w.map(&items, |x| x * x), squares, "{threads:?}");
            }
        }
        for bad in [0, 257] {
            let err = Workers::new(Some(bad)).unwrap_err().to_string();
            assert!(
                err.contains("num_threads") && err.contains("[1, 256]"),
                "{err}"
            );
        }
    }

    /// A panicking job (a bug) reaches the caller, whichever thread ran it,
    /// and the workers stay usable.
    #[test]
    fn a_panic_reaches_the_caller_and_the_workers_recover() {
        for threads in [Some(1), Some(2), Some(3)] {
            let w = Workers::new(threads).expect("workers");
            for bad in [0, 5, 9] {
                let mut v = vec![0usize; 40];
                let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                    w.for_each_chunk(&mut v, 4, |k, _| assert!(k != bad, "chunk {k}"));
                }));
                assert!(r.is_err(), "{threads:?} {bad}");
                let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                    w.map(&[0, 1, 2, 3, 4, 5, 6, 7, 8, 9], |&k| assert!(k != bad))
                }));
                assert!(r.is_err(), "{threads:?} {bad}");
                let mut ok = vec![1usize; 40];
                w.for_each_chunk(&mut ok, 4, |_, c| c.iter_mut().for_each(|x| *x *= 2));
                assert!(ok.iter().all(|&x| x == 2));
            }
        }
    }
}
