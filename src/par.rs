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
///
/// # Safety
/// [`for_each_share`] and the denoiser's panel writers hand each thread index its own mutable
/// data, so an implementation must guarantee: `threads() ≥ 1` and never changes; `run(f)` calls
/// `f(t)` exactly once for every `t < threads()` (never an index twice, never concurrently with
/// itself), and every call has returned (or its panic has been caught) before `run` returns or
/// unwinds.
pub unsafe trait Parallel: Sync {
    /// Number of thread indices `run` passes.
    fn threads(&self) -> usize;
    /// Run `f(t)` for every `t < threads()` and wait for all.
    fn run(&self, f: &(dyn Fn(usize) + Sync));
}

/// Runs every phase on the calling thread (one thread index).
#[derive(Debug, Default, Clone, Copy)]
pub struct Serial;

// SAFETY: one index, called once on the caller's thread.
unsafe impl Parallel for Serial {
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
    busy: AtomicBool,     // a phase is in flight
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
            busy: AtomicBool::new(false),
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

// SAFETY: `run` calls f(0) on the caller and f(t) once on worker t for every t < threads, and
// waits for every worker (panics caught) before returning; a call while a phase is in flight
// (from another thread, or nested inside a job) runs every index on its own caller instead.
unsafe impl Parallel for Pool {
    fn threads(&self) -> usize {
        self.threads
    }

    fn run(&self, f: &(dyn Fn(usize) + Sync)) {
        if self.threads == 1 {
            return f(0);
        }
        // one phase at a time: a second caller (another thread sharing the pool, or a job that
        // calls the pool again) runs its indices in order on its own thread
        if self
            .shared
            .busy
            .compare_exchange(false, true, Ordering::AcqRel, Ordering::Acquire)
            .is_err()
        {
            for t in 0..self.threads {
                f(t);
            }
            return;
        }
        struct Release<'a>(&'a AtomicBool);
        impl Drop for Release<'_> {
            fn drop(&mut self) {
                self.0.store(false, Ordering::Release);
            }
        }
        let _release = Release(&self.shared.busy);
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

/// Run `f(scratch, first, share)` on the pool: `items` holds `units` units of `unit` elements
/// each, thread `t` gets the contiguous share [`share`]`(units, t, n)` of them (`first` = index
/// of its first unit) and `scratch[t]` for itself, with `n = min(par.threads(), scratch.len(),
/// units)` threads taking part. A thread with an empty share is not called. Every unit is
/// processed by exactly one call, so a result that is a function of its unit alone does not
/// depend on the thread count. A panic in any call reaches the caller ([`Parallel::run`]).
///
/// This is how the engine hands disjoint mutable data to the workers: the split is done here,
/// once, and checked. (The denoiser's matrix products are the one exception: their thread
/// shares are column panels, not contiguous slices, written through the GEMM's raw panel API.)
///
/// # Panics
/// If `items.len()` is not a multiple of `unit`, or `scratch` is empty while there is work.
pub fn for_each_share<S: Send, T: Send>(
    par: &dyn Parallel,
    scratch: &mut [S],
    items: &mut [T],
    unit: usize,
    f: &(dyn Fn(&mut S, usize, &mut [T]) + Sync),
) {
    let units = items.len().checked_div(unit).unwrap_or(0);
    assert_eq!(units * unit, items.len(), "for_each_share: items are not whole units");
    assert!(units == 0 || !scratch.is_empty(), "for_each_share: no scratch for the work");
    let threads = par.threads().min(scratch.len()).min(units);
    if threads <= 1 {
        if let (Some(s), true) = (scratch.first_mut(), units > 0) {
            f(s, 0, items);
        }
        return;
    }
    let sp = SyncPtr(scratch.as_mut_ptr());
    let ip = SyncPtr(items.as_mut_ptr());
    par.run(&|t| {
        if t >= threads {
            return;
        }
        // non-empty: threads ≤ units
        let (u0, u1) = share(units, t, threads);
        // SAFETY: t < threads <= scratch.len(), and each index t is passed to exactly one call
        // of this phase, so scratch[t] has one user; the shares [u0, u1) of different t are
        // disjoint and lie within the `units * unit` elements of `items`. Both slices are
        // borrowed mutably for the whole phase, which `run` does not outlive.
        let (s, chunk) = unsafe {
            (
                &mut *sp.get().add(t),
                std::slice::from_raw_parts_mut(ip.get().add(u0 * unit), (u1 - u0) * unit),
            )
        };
        f(s, u0, chunk);
    });
}

/// [`for_each_share`] without per-thread scratch, on at most `max_threads` (≥ 1) threads:
/// `f(first, chunk)`.
pub fn for_each_chunk<T: Send>(
    par: &dyn Parallel,
    max_threads: usize,
    items: &mut [T],
    unit: usize,
    f: &(dyn Fn(usize, &mut [T]) + Sync),
) {
    let mut tokens = [(); crate::limits::MAX_THREADS];
    let n = max_threads.clamp(1, tokens.len());
    for_each_share(par, &mut tokens[..n], items, unit, &|_, first, chunk| f(first, chunk));
}

/// A raw pointer that may be shared with pool workers writing disjoint regions. Only for the
/// kernels' raw panel writers, whose disjoint regions are not contiguous slices; everything
/// else goes through [`for_each_share`].
#[derive(Debug, Clone, Copy)]
pub(crate) struct SyncPtr<T>(pub *mut T);

impl<T> SyncPtr<T> {
    /// The pointer (a method, so closures capture the `Sync` wrapper, not the raw field).
    #[inline(always)]
    pub fn get(&self) -> *mut T {
        self.0
    }
}
// SAFETY: users only write disjoint elements from different threads (documented at each use),
// which is sound for element types that may be sent between threads.
unsafe impl<T: Send> Sync for SyncPtr<T> {}
// SAFETY: as above.
unsafe impl<T: Send> Send for SyncPtr<T> {}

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
    fn every_unit_is_processed_once_whatever_the_thread_count() {
        for threads in 1..=4 {
            let pool = Pool::new(threads, Duration::from_micros(100)).unwrap();
            for units in 0..9 {
                let mut items = vec![0u32; units * 3];
                let mut calls = vec![0usize; 5];
                for_each_share(&pool, &mut calls, &mut items, 3, &|c, first, chunk| {
                    *c += 1;
                    for (u, unit) in chunk.chunks_mut(3).enumerate() {
                        for x in unit {
                            *x += (first + u) as u32 + 1;
                        }
                    }
                });
                let want: Vec<u32> = (0..units).flat_map(|u| [u as u32 + 1; 3]).collect();
                assert_eq!(items, want, "threads {threads}, units {units}");
                assert!(calls.iter().all(|&c| c <= 1));
                assert_eq!(calls.iter().sum::<usize>(), units.min(threads));
            }
        }
    }

    #[test]
    fn a_panic_inside_a_share_reaches_the_caller() {
        let pool = Pool::new(2, Duration::from_micros(100)).unwrap();
        let mut items = vec![0u8; 4];
        let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            for_each_chunk(&pool, 2, &mut items, 1, &|first, _| {
                if first > 0 {
                    panic!("share {first} fails");
                }
            })
        }));
        assert!(r.is_err());
        let mut after = vec![0u8; 4];
        for_each_chunk(&pool, 2, &mut after, 1, &|_, c| c.fill(7));
        assert_eq!(after, [7; 4], "the pool serves on");
    }

    #[test]
    fn a_nested_or_concurrent_phase_runs_on_its_caller() {
        let pool = Pool::new(2, Duration::from_micros(100)).unwrap();
        // nested: a share calls the pool again
        let mut outer = vec![0u32; 4];
        for_each_chunk(&pool, 2, &mut outer, 1, &|first, chunk| {
            let mut inner = vec![0u32; 6];
            for_each_chunk(&pool, 2, &mut inner, 1, &|f, c| {
                for (i, x) in c.iter_mut().enumerate() {
                    *x = (f + i) as u32;
                }
            });
            assert_eq!(inner, [0, 1, 2, 3, 4, 5]);
            for (i, x) in chunk.iter_mut().enumerate() {
                *x = (first + i) as u32 + 10;
            }
        });
        assert_eq!(outer, [10, 11, 12, 13]);
        // concurrent: two threads share the pool
        std::thread::scope(|s| {
            for k in 0..2u32 {
                let pool = &pool;
                s.spawn(move || {
                    for _ in 0..200 {
                        let mut v = vec![0u32; 8];
                        for_each_chunk(pool, 2, &mut v, 1, &|f, c| {
                            for (i, x) in c.iter_mut().enumerate() {
                                *x = (f + i) as u32 * 2 + k;
                            }
                        });
                        let want: Vec<u32> = (0..8).map(|i| i * 2 + k).collect();
                        assert_eq!(v, want);
                    }
                });
            }
        });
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
