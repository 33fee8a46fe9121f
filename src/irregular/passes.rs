//! What the irregular lattice's steps share to run a pass over nodes or bonds on several threads
//! with the same bits as on one: a range cut into whole blocks of `BLOCK` entries, one contiguous
//! part per thread, every output written by one part, every sum taken per block and then added in
//! block order (so the order of a sum is never the thread count's business).

#[cfg(feature = "parallel")]
use crate::workers::Workers;

/// Entries per block of a pass's sums: fixed, so that the sums' order does not depend on the
/// thread count.
pub const BLOCK: usize = 2048;

/// A raw pointer shared by the parts of a pass, each writing a disjoint range of it.
#[derive(Clone, Copy)]
pub(crate) struct Out<T>(pub(crate) *mut T);
// SAFETY: every pass hands each part a disjoint index range of the pointee.
unsafe impl<T> Send for Out<T> {}
unsafe impl<T> Sync for Out<T> {}
impl<T> Out<T> {
    pub(crate) fn of(v: &mut [T]) -> Out<T> {
        Out(v.as_mut_ptr())
    }
    /// SAFETY: `i` in the caller's own range, the buffer alive for the pass.
    #[inline(always)]
    pub(crate) unsafe fn write(&self, i: usize, v: T) {
        unsafe { *self.0.add(i) = v }
    }
    /// SAFETY: as `write`.
    #[inline(always)]
    pub(crate) unsafe fn read(&self, i: usize) -> T
    where
        T: Copy,
    {
        unsafe { *self.0.add(i) }
    }
}

/// The threads a step's passes run on (the calling thread and `threads − 1` workers).
pub(crate) struct Passes {
    #[cfg(feature = "parallel")]
    workers: Option<Workers>,
}

impl Passes {
    /// `threads` 0 for every core; 1 (or a build without the `parallel` feature) runs every pass
    /// on the calling thread.
    pub(crate) fn new(threads: usize) -> Passes {
        #[cfg(not(feature = "parallel"))]
        {
            let _ = threads;
            Passes {}
        }
        #[cfg(feature = "parallel")]
        {
            let threads = crate::workers::resolve_threads(threads).max(1);
            Passes {
                workers: (threads > 1)
                    .then(|| Workers::new(threads - 1).ok())
                    .flatten(),
            }
        }
    }

    pub(crate) fn threads(&self) -> usize {
        #[cfg(feature = "parallel")]
        {
            self.workers.as_ref().map_or(1, |w| w.len() + 1)
        }
        #[cfg(not(feature = "parallel"))]
        {
            1
        }
    }

    /// Runs `f(lo, hi)` over `0..n` cut into whole blocks, one contiguous part per thread.
    pub(crate) fn run<F: Fn(usize, usize) + Sync>(&self, n: usize, f: F) {
        let parts = self.threads();
        let blocks = n.div_ceil(BLOCK);
        let cut = |i: usize| ((blocks * i / parts) * BLOCK).min(n);
        #[cfg(feature = "parallel")]
        if let Some(w) = &self.workers {
            w.run(|i| f(cut(i), cut(i + 1)));
            return;
        }
        let _ = cut;
        f(0, n);
    }
}
