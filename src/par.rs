//! A fixed pool of worker threads for data-parallel phases with a deterministic split.
//!
//! [`Pool::run`] calls `f(t)` once for every thread index `t < threads()` — index 0 on the
//! caller's thread — and returns when all have finished. Callers split work by fixed rules
//! (column panels, candidates, encoders) so that every output element is computed by exactly one
//! thread in the same order whatever the thread count. Workers spin briefly for the next phase,
//! then park; nothing allocates after [`Pool::new`].

use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// Something that can run a phase on `threads()` threads.
pub trait Parallel: Sync {
    /// Number of thread indices `run` passes.
    fn threads(&self) -> usize;
    /// Run `f(t)` for every `t < threads()` and wait for all.
    fn run(&self, f: &(dyn Fn(usize) + Sync));
}

/// Runs every phase on the calling thread (one thread index).
#[derive(Debug, Default, Clone, Copy)]
pub struct Serial;

impl Parallel for Serial {
    fn threads(&self) -> usize {
        1
    }
    fn run(&self, f: &(dyn Fn(usize) + Sync)) {
        f(0)
    }
}

/// The `[lo, hi)` share of `n` items for thread `t` of `threads` (contiguous, balanced).
pub fn share(n: usize, t: usize, threads: usize) -> (usize, usize) {
    (n * t / threads, n * (t + 1) / threads)
}

type Job = *const (dyn Fn(usize) + Sync);

struct Shared {
    job: AtomicU64, // epoch; the job pointer lives in `slot`
    slot: std::sync::Mutex<Option<SendJob>>,
    done: AtomicUsize,
    stop: AtomicBool,
    panicked: AtomicBool, // a worker's share of the current job panicked
    spin: Duration,
}

#[derive(Clone, Copy)]
struct SendJob(Job);
// SAFETY: the pointer is only dereferenced while `Pool::run` keeps the closure alive and
// borrowed; the closure itself is `Sync`.
unsafe impl Send for SendJob {}

/// A pool of `threads − 1` workers plus the caller.
pub struct Pool {
    shared: Arc<Shared>,
    workers: Vec<JoinHandle<()>>,
    threads: usize,
}

impl std::fmt::Debug for Pool {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Pool").field("threads", &self.threads).finish()
    }
}

impl Pool {
    /// Start `threads − 1` workers (`threads ≥ 1`). Workers spin for `spin` waiting for a phase
    /// before parking.
    pub fn new(threads: usize, spin: Duration) -> std::io::Result<Self> {
        let threads = threads.max(1);
        let shared = Arc::new(Shared {
            job: AtomicU64::new(0),
            slot: std::sync::Mutex::new(None),
            done: AtomicUsize::new(0),
            stop: AtomicBool::new(false),
            panicked: AtomicBool::new(false),
            spin,
        });
        let mut workers = Vec::new();
        for t in 1..threads {
            let s = shared.clone();
            workers.push(
                std::thread::Builder::new()
                    .name(format!("partdex-worker-{t}"))
                    .spawn(move || worker(s, t))?,
            );
        }
        Ok(Self { shared, workers, threads })
    }
}

fn worker(s: Arc<Shared>, t: usize) {
    let mut seen = 0u64;
    loop {
        let start = Instant::now();
        let mut epoch = s.job.load(Ordering::Acquire);
        let mut spins = 0u32;
        let mut parked = false;
        while epoch == seen && !s.stop.load(Ordering::Acquire) {
            spins = spins.wrapping_add(1);
            // the clock is read only every 1024 polls: reading it costs more than a poll
            if parked || (spins.is_multiple_of(1024) && start.elapsed() >= s.spin) {
                parked = true;
                std::thread::park_timeout(Duration::from_millis(50));
            } else if spins.is_multiple_of(256) {
                std::thread::yield_now();
            } else {
                std::hint::spin_loop();
            }
            epoch = s.job.load(Ordering::Acquire);
        }
        if s.stop.load(Ordering::Acquire) {
            return;
        }
        seen = epoch;
        let job = s.slot.lock().ok().and_then(|g| *g);
        if let Some(SendJob(ptr)) = job {
            // a panicking job still counts as done (else `run` would wait forever); `run`
            // re-raises it on the calling thread
            let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                // SAFETY: `run` published this pointer for epoch `seen` and does not return or
                // unwind (so the closure stays alive) until `done` counts this worker.
                unsafe { (*ptr)(t) }
            }));
            if r.is_err() {
                s.panicked.store(true, Ordering::Release);
            }
        }
        s.done.fetch_add(1, Ordering::AcqRel);
    }
}

impl Parallel for Pool {
    fn threads(&self) -> usize {
        self.threads
    }

    fn run(&self, f: &(dyn Fn(usize) + Sync)) {
        if self.threads == 1 {
            return f(0);
        }
        // SAFETY: the 'static lifetime is a lie confined to this call: the pointer is cleared
        // and every worker has finished with it before `run` returns.
        let ptr: Job = unsafe {
            std::mem::transmute::<&(dyn Fn(usize) + Sync), &'static (dyn Fn(usize) + Sync)>(f)
        };
        if let Ok(mut g) = self.shared.slot.lock() {
            *g = Some(SendJob(ptr));
        }
        self.shared.done.store(0, Ordering::Release);
        self.shared.job.fetch_add(1, Ordering::AcqRel);
        for w in &self.workers {
            w.thread().unpark();
        }
        // the caller's share may panic too: wait for the workers before unwinding, so none
        // uses the closure after it is gone
        let mine = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| f(0)));
        let want = self.threads - 1;
        let mut spins = 0u32;
        while self.shared.done.load(Ordering::Acquire) < want {
            // spin a little, then let a descheduled worker run (matters when cores are shared)
            spins = spins.saturating_add(1);
            if spins < 2048 {
                std::hint::spin_loop();
            } else {
                std::thread::yield_now();
            }
        }
        if let Ok(mut g) = self.shared.slot.lock() {
            *g = None;
        }
        if let Err(payload) = mine {
            self.shared.panicked.store(false, Ordering::Release);
            std::panic::resume_unwind(payload);
        }
        if self.shared.panicked.swap(false, Ordering::AcqRel) {
            panic!("a pool worker panicked while running a job (its message is in the log)");
        }
    }
}

impl Drop for Pool {
    fn drop(&mut self) {
        self.shared.stop.store(true, Ordering::Release);
        for w in &self.workers {
            w.thread().unpark();
        }
        for w in self.workers.drain(..) {
            let _ = w.join();
        }
    }
}

/// A raw pointer that may be shared with pool workers writing disjoint regions.
#[derive(Debug, Clone, Copy)]
pub struct SyncPtr<T>(pub *mut T);

impl<T> SyncPtr<T> {
    /// The pointer (a method, so closures capture the `Sync` wrapper, not the raw field).
    #[inline(always)]
    pub fn get(&self) -> *mut T {
        self.0
    }
}
// SAFETY: users only write disjoint elements from different threads (documented at each use).
unsafe impl<T> Sync for SyncPtr<T> {}
// SAFETY: as above.
unsafe impl<T> Send for SyncPtr<T> {}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_panicking_job_is_raised_on_the_caller_and_the_pool_keeps_working() {
        let pool = Pool::new(3, Duration::from_micros(100)).unwrap();
        for bad in 0..3 {
            let ran = AtomicUsize::new(0);
            let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                pool.run(&|t| {
                    ran.fetch_add(1, Ordering::Relaxed);
                    if t == bad {
                        panic!("job {t} fails");
                    }
                })
            }));
            assert!(r.is_err(), "index {bad}: the panic must reach the caller");
            assert_eq!(ran.load(Ordering::Relaxed), 3, "index {bad}: every index ran");
            let hits = AtomicUsize::new(0);
            pool.run(&|_| {
                hits.fetch_add(1, Ordering::Relaxed);
            });
            assert_eq!(hits.load(Ordering::Relaxed), 3, "index {bad}: the pool serves on");
        }
    }

    #[test]
    fn every_index_runs_once_per_phase() {
        let pool = Pool::new(3, Duration::from_micros(100)).unwrap();
        let hits: Vec<AtomicUsize> = (0..3).map(|_| AtomicUsize::new(0)).collect();
        for _ in 0..200 {
            pool.run(&|t| {
                hits[t].fetch_add(1, Ordering::Relaxed);
            });
        }
        assert!(hits.iter().all(|h| h.load(Ordering::Relaxed) == 200));
        assert_eq!(share(10, 0, 3), (0, 3));
        assert_eq!(share(10, 2, 3), (6, 10));
    }
}
