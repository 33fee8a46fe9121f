//! Persistent worker threads for the step's row chunks.
//!
//! A step of a 100k-bond lattice takes about a tenth of a millisecond: waking a sleeping thread
//! pool for every step (tens of microseconds) eats much of what a second thread gains. These
//! workers instead spin on an atomic counter between steps for a short while (then yield, then
//! nap), so a step is handed over in well under a microsecond while a run is going, and an idle
//! stepper costs nothing after a few milliseconds.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicBool, AtomicPtr, AtomicU64, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// A task handed to one worker: `call(data)`.
type Call = unsafe fn(*mut ());

struct Slot {
    /// Bumped by the stepping thread when it posts a task.
    posted: AtomicU64,
    /// Set to `posted` by the worker when the task is done.
    done: AtomicU64,
    data: AtomicPtr<()>,
    call: AtomicPtr<()>,
    panicked: AtomicBool,
    stop: AtomicBool,
}

/// A requested thread count: 0 means every core.
pub fn resolve_threads(threads: usize) -> usize {
    if threads == 0 {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    } else {
        threads
    }
}

pub struct Workers {
    slots: Vec<Arc<Slot>>,
    threads: Vec<JoinHandle<()>>,
}

/// Spin this long for the next task before yielding, yield this long before napping, and nap
/// briefly this long before sleeping a millisecond at a time.
const SPIN: Duration = Duration::from_micros(50);
const YIELD: Duration = Duration::from_millis(2);
const NAP: Duration = Duration::from_millis(20);

fn wait_until(mut ready: impl FnMut() -> bool) {
    let t0 = Instant::now();
    let mut n = 0u32;
    while !ready() {
        n = n.wrapping_add(1);
        if !n.is_multiple_of(64) {
            std::hint::spin_loop();
            continue;
        }
        let waited = t0.elapsed();
        if waited < SPIN {
            std::hint::spin_loop();
        } else if waited < YIELD {
            std::thread::yield_now();
        } else if waited < NAP {
            std::thread::sleep(Duration::from_micros(50));
        } else {
            // Idle for a while (between batches, or a stepper kept after its run): wake rarely.
            std::thread::sleep(Duration::from_millis(1));
        }
    }
}

impl Workers {
    /// `n` worker threads besides the stepping thread.
    pub fn new(n: usize) -> std::io::Result<Workers> {
        let mut slots = Vec::with_capacity(n);
        let mut threads = Vec::with_capacity(n);
        for i in 0..n {
            let slot = Arc::new(Slot {
                posted: AtomicU64::new(0),
                done: AtomicU64::new(0),
                data: AtomicPtr::new(std::ptr::null_mut()),
                call: AtomicPtr::new(std::ptr::null_mut()),
                panicked: AtomicBool::new(false),
                stop: AtomicBool::new(false),
            });
            let s = slot.clone();
            threads.push(
                std::thread::Builder::new()
                    .name(format!("dlsm-step-{}", i + 1))
                    .spawn(move || worker(&s))?,
            );
            slots.push(slot);
        }
        Ok(Workers { slots, threads })
    }

    pub fn len(&self) -> usize {
        self.slots.len()
    }

    pub fn is_empty(&self) -> bool {
        self.slots.is_empty()
    }

    /// Runs `f(0)` on the calling thread and `f(1..=len)` on the workers, and returns when all are
    /// done. A panic in any of them is raised here after all have finished.
    pub fn run<F: Fn(usize) + Sync>(&self, f: F) {
        struct Task<'a, F> {
            f: &'a F,
            index: usize,
        }
        unsafe fn call<F: Fn(usize) + Sync>(p: *mut ()) {
            // SAFETY: `p` points to a `Task<F>` that `run` keeps alive until the task is done.
            let t = unsafe { &*(p as *const Task<F>) };
            (t.f)(t.index);
        }
        let tasks: Vec<Task<F>> = (0..self.slots.len())
            .map(|i| Task {
                f: &f,
                index: i + 1,
            })
            .collect();
        // Waits for every posted task even if the calling thread's own part panics, so that no
        // worker is left holding a pointer into this frame.
        struct WaitAll<'a>(&'a [Arc<Slot>], Vec<u64>);
        impl Drop for WaitAll<'_> {
            fn drop(&mut self) {
                for (s, &gen) in self.0.iter().zip(&self.1) {
                    wait_until(|| s.done.load(Ordering::Acquire) == gen);
                }
            }
        }
        let mut gens = Vec::with_capacity(self.slots.len());
        for (s, t) in self.slots.iter().zip(&tasks) {
            s.data
                .store(t as *const Task<F> as *mut (), Ordering::Relaxed);
            s.call
                .store(call::<F> as Call as *mut (), Ordering::Relaxed);
            gens.push(s.posted.fetch_add(1, Ordering::Release) + 1);
        }
        let wait = WaitAll(&self.slots, gens);
        f(0);
        drop(wait);
        for s in &self.slots {
            if s.panicked.swap(false, Ordering::Relaxed) {
                panic!("a step worker thread panicked");
            }
        }
    }
}

fn worker(s: &Slot) {
    let mut seen = 0u64;
    loop {
        wait_until(|| s.posted.load(Ordering::Acquire) != seen || s.stop.load(Ordering::Relaxed));
        if s.stop.load(Ordering::Relaxed) {
            return;
        }
        seen = s.posted.load(Ordering::Acquire);
        let data = s.data.load(Ordering::Relaxed);
        // SAFETY: `call` was stored from a `Call` by `run` for this `data`, before `posted`.
        let call: Call =
            unsafe { std::mem::transmute::<*mut (), Call>(s.call.load(Ordering::Relaxed)) };
        // SAFETY: `run` keeps `data` alive until `done` says this task is over.
        if catch_unwind(AssertUnwindSafe(|| unsafe { call(data) })).is_err() {
            s.panicked.store(true, Ordering::Relaxed);
        }
        s.done.store(seen, Ordering::Release);
    }
}

impl Drop for Workers {
    fn drop(&mut self) {
        for s in &self.slots {
            s.stop.store(true, Ordering::Relaxed);
        }
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::atomic::AtomicUsize;

    #[test]
    fn every_index_runs_once_per_call() {
        let w = Workers::new(3).unwrap();
        let hits: Vec<AtomicUsize> = (0..4).map(|_| AtomicUsize::new(0)).collect();
        for _ in 0..1000 {
            w.run(|i| {
                hits[i].fetch_add(1, Ordering::Relaxed);
            });
        }
        for h in &hits {
            assert_eq!(h.load(Ordering::Relaxed), 1000);
        }
    }

    #[test]
    fn a_panicking_task_is_reported_and_the_workers_go_on() {
        let w = Workers::new(1).unwrap();
        let r = catch_unwind(AssertUnwindSafe(|| w.run(|i| assert_ne!(i, 1, "boom"))));
        assert!(r.is_err());
        let n = AtomicUsize::new(0);
        w.run(|_| {
            n.fetch_add(1, Ordering::Relaxed);
        });
        assert_eq!(n.load(Ordering::Relaxed), 2);
    }
}
