//! The global allocator of the memory-reporting benches: the recycling allocator the training
//! binaries use, with a count of the live and the peak requested bytes.

use std::alloc::{GlobalAlloc, Layout};
use std::sync::atomic::{AtomicUsize, Ordering};

pub struct Counting;
static CURRENT: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);

/// Large freed blocks are reused, not returned to the OS.
static INNER: autograd::RecyclingAlloc = autograd::RecyclingAlloc::new(2 << 30);

// SAFETY: forwards every call unchanged to the recycling allocator, adding only counters.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let now = CURRENT.fetch_add(layout.size(), Ordering::Relaxed) + layout.size();
        PEAK.fetch_max(now, Ordering::Relaxed);
        unsafe { INNER.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        CURRENT.fetch_sub(layout.size(), Ordering::Relaxed);
        unsafe { INNER.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static ALLOCATOR: Counting = Counting;

/// The peak MiB that `step` allocates on top of what was live before it.
pub fn peak_mib(step: impl FnOnce()) -> f64 {
    let base = CURRENT.load(Ordering::SeqCst);
    PEAK.store(base, Ordering::SeqCst);
    step();
    (PEAK.load(Ordering::SeqCst) - base) as f64 / (1 << 20) as f64
}
