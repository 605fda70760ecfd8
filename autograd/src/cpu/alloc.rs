//! A global allocator that keeps large blocks for reuse instead of returning them to the OS.
//!
//! Why: a training step allocates the same large tensors every step. glibc hands blocks of
//! 32 MiB and more (and many smaller ones) back to the kernel on free, so every step pays a page
//! fault per 4 KiB page again; on the project's VMs that costs about 0.45 ms per MiB, four times
//! the cost of writing the memory. Keeping freed blocks of at least 64 KiB in a bounded cache
//! and handing them out again for requests of the same (rounded) size removes that cost.
//!
//! The cache never raises the process's peak of large blocks allocated: a request it cannot
//! serve first gives back to the system cached blocks, the smallest first, as many bytes as
//! needed to keep large blocks in use plus cached within the most that were ever in use at once.
//! Without that rule, blocks of one size waiting for reuse while a step allocated others raised
//! the peak of a 360x640 training step from 774 to 1092 MiB. (The resident peak can still be
//! higher than with the oldest given back first: a cached block is resident whole, a block in
//! use may not be; benches/README.md measures both.)
//!
//! Libraries cannot choose the allocator; binaries opt in:
//! ```no_run
//! #[global_allocator]
//! static ALLOC: autograd::RecyclingAlloc = autograd::RecyclingAlloc::new(4 << 30);
//!
//! fn main() {}
//! ```

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

/// Requests smaller than this go straight to the system allocator.
const MIN_CACHED: usize = 64 << 10;
/// Large sizes are rounded up to a multiple of this, so near-equal requests share blocks.
const GRANULE: usize = 64 << 10;
/// Most blocks the cache holds at once (a fixed table: the allocator cannot allocate).
const SLOTS: usize = 512;

#[derive(Clone, Copy)]
struct Slot {
    ptr: usize,
    size: usize,
    align: usize,
    /// When the block was cached (a counter): the oldest is evicted first.
    stamp: u64,
}

const EMPTY: Slot = Slot {
    ptr: 0,
    size: 0,
    align: 0,
    stamp: 0,
};

struct Cache {
    slots: [Slot; SLOTS],
    /// Bytes held for reuse.
    bytes: usize,
    /// Bytes of large blocks handed out and not yet freed, and the most there ever were.
    live: usize,
    high: usize,
    clock: u64,
}

impl Cache {
    /// Removes the cached block with the least `key`, if any.
    fn pop_min_by_key<K: Ord>(&mut self, key: impl Fn(&Slot) -> K) -> Option<Slot> {
        let first = (0..SLOTS)
            .filter(|&i| self.slots[i].ptr != 0)
            .min_by_key(|&i| key(&self.slots[i]))?;
        let slot = std::mem::replace(&mut self.slots[first], EMPTY);
        self.bytes -= slot.size;
        Some(slot)
    }

    /// Removes the oldest cached block, if any.
    fn pop_oldest(&mut self) -> Option<Slot> {
        self.pop_min_by_key(|s| s.stamp)
    }

    /// Removes the smallest cached block (the oldest of those), if any.
    fn pop_smallest(&mut self) -> Option<Slot> {
        self.pop_min_by_key(|s| (s.size, s.stamp))
    }
}

/// The system allocator with a cache of freed large blocks of at most `limit` bytes in all.
pub struct RecyclingAlloc {
    limit: AtomicUsize,
    cache: Mutex<Cache>,
}

impl RecyclingAlloc {
    pub const fn new(limit: usize) -> Self {
        RecyclingAlloc {
            limit: AtomicUsize::new(limit),
            cache: Mutex::new(Cache {
                slots: [EMPTY; SLOTS],
                bytes: 0,
                live: 0,
                high: 0,
                clock: 0,
            }),
        }
    }

    /// Changes the cache's bound (0 turns caching off); blocks above it are freed as they
    /// come back.
    pub fn set_limit(&self, bytes: usize) {
        self.limit.store(bytes, Ordering::Relaxed);
    }

    /// Bytes currently held for reuse.
    pub fn cached_bytes(&self) -> usize {
        self.lock().bytes
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Cache> {
        // A panic cannot happen while the lock is held; recover rather than abort if it did.
        self.cache.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// The layout actually requested from the system for a large `layout`.
    fn rounded(layout: Layout) -> Layout {
        let size = layout.size().div_ceil(GRANULE) * GRANULE;
        // Cannot fail: the size only grew to a multiple of 64 KiB, the alignment is unchanged.
        Layout::from_size_align(size, layout.align()).unwrap_or(layout)
    }

    /// A cached block of exactly this rounded layout, removed from the cache.
    fn take(&self, layout: Layout) -> Option<*mut u8> {
        let mut c = self.lock();
        let i = c
            .slots
            .iter()
            .position(|s| s.ptr != 0 && s.size == layout.size() && s.align == layout.align())?;
        let slot = std::mem::replace(&mut c.slots[i], EMPTY);
        c.bytes -= slot.size;
        c.live += slot.size;
        c.high = c.high.max(c.live);
        Some(slot.ptr as *mut u8)
    }

    /// Counts a block of `size` bytes as in use, first removing cached blocks, the smallest
    /// first, until in-use plus cached bytes stay within the high-water mark (or `out` is full);
    /// fills `out` with them (the caller gives them back to the system) and returns how many,
    /// and whether enough were removed. Smallest first, because a block given back costs a page
    /// fault per 4 KiB when it is needed again: evicting the oldest, a step's 64 MiB gradient
    /// went back to make room for a 1 MiB request and was faulted in afresh every step (the
    /// dynamic filter's fwd+bwd: 35 ms, 12 k faults a step).
    fn make_room(&self, size: usize, out: &mut [Slot; 8]) -> (usize, bool) {
        let mut c = self.lock();
        let bound = c.high.max(c.live + size);
        let mut n = 0;
        while c.live + c.bytes + size > bound && n < out.len() {
            let Some(smallest) = c.pop_smallest() else {
                break;
            };
            out[n] = smallest;
            n += 1;
        }
        let done = c.live + c.bytes + size <= bound || c.bytes == 0;
        if done {
            c.live += size;
            c.high = bound;
        }
        (n, done)
    }

    /// A block of this rounded layout from the system, after making room for it in the cache's
    /// bound on the peak (see the module's comment).
    unsafe fn fresh(&self, layout: Layout, zeroed: bool) -> *mut u8 {
        let mut evicted = [EMPTY; 8];
        loop {
            let (n, done) = self.make_room(layout.size(), &mut evicted);
            // SAFETY: blocks removed from the cache are owned by nobody else.
            release(&evicted[..n]);
            if done {
                break;
            }
        }
        if zeroed {
            System.alloc_zeroed(layout)
        } else {
            System.alloc(layout)
        }
    }

    /// Caches a block of this rounded layout, evicting the oldest blocks if needed; fills
    /// `out` with the blocks the caller must give back to the system (evicted ones, or this
    /// one when it cannot be kept) and returns how many.
    fn put(&self, ptr: *mut u8, layout: Layout, out: &mut [Slot; 8]) -> usize {
        let limit = self.limit.load(Ordering::Relaxed);
        let mut c = self.lock();
        c.live -= layout.size();
        if layout.size() > limit {
            out[0] = slot_of(ptr, layout, 0);
            return 1;
        }
        let mut n = 0;
        while n < out.len() - 1 {
            let free = c.slots.iter().position(|s| s.ptr == 0);
            if let (Some(free), true) = (free, c.bytes + layout.size() <= limit) {
                c.clock += 1;
                c.slots[free] = slot_of(ptr, layout, c.clock);
                c.bytes += layout.size();
                return n;
            }
            let Some(oldest) = c.pop_oldest() else {
                break;
            };
            out[n] = oldest;
            n += 1;
        }
        out[n] = slot_of(ptr, layout, 0);
        n + 1
    }
}

/// Gives blocks taken out of the cache (or never let in) back to the system.
///
/// # Safety
/// Each slot is a block allocated from `System` with its size and alignment, owned by nobody.
unsafe fn release(slots: &[Slot]) {
    for s in slots {
        System.dealloc(
            s.ptr as *mut u8,
            Layout::from_size_align_unchecked(s.size, s.align),
        );
    }
}

fn slot_of(ptr: *mut u8, layout: Layout, stamp: u64) -> Slot {
    Slot {
        ptr: ptr as usize,
        size: layout.size(),
        align: layout.align(),
        stamp,
    }
}

// SAFETY: every block handed out comes from `System` with the rounded layout that `dealloc`
// recomputes from the caller's layout, and a cached block is owned by the cache alone until it
// is handed out again.
unsafe impl GlobalAlloc for RecyclingAlloc {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if layout.size() < MIN_CACHED {
            return System.alloc(layout);
        }
        let layout = Self::rounded(layout);
        self.take(layout)
            .unwrap_or_else(|| self.fresh(layout, false))
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        if layout.size() < MIN_CACHED {
            return System.alloc_zeroed(layout);
        }
        let rounded = Self::rounded(layout);
        match self.take(rounded) {
            Some(ptr) => {
                // Writing zeros over reused memory is cheaper than faulting in fresh pages.
                std::ptr::write_bytes(ptr, 0, layout.size());
                ptr
            }
            None => self.fresh(rounded, true),
        }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        if layout.size() < MIN_CACHED {
            return System.dealloc(ptr, layout);
        }
        let layout = Self::rounded(layout);
        let mut evicted = [EMPTY; 8];
        let n = self.put(ptr, layout, &mut evicted);
        // SAFETY: the caller gave this block up; evicted ones were the cache's alone.
        release(&evicted[..n]);
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if layout.size() < MIN_CACHED && new_size < MIN_CACHED {
            return System.realloc(ptr, layout, new_size);
        }
        let new_layout = Layout::from_size_align_unchecked(new_size, layout.align());
        if layout.size() >= MIN_CACHED
            && new_size >= MIN_CACHED
            && Self::rounded(layout).size() == Self::rounded(new_layout).size()
        {
            return ptr; // the block already has room
        }
        let new = self.alloc(new_layout);
        if !new.is_null() {
            std::ptr::copy_nonoverlapping(ptr, new, layout.size().min(new_size));
            self.dealloc(ptr, layout);
        }
        new
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Allocates `n` blocks of `layout`, frees them in order and returns their addresses.
    unsafe fn allocated_then_freed(a: &RecyclingAlloc, layout: Layout, n: usize) -> Vec<*mut u8> {
        let ps: Vec<*mut u8> = (0..n).map(|_| a.alloc(layout)).collect();
        for &p in &ps {
            a.dealloc(p, layout);
        }
        ps
    }

    #[test]
    fn a_freed_large_block_is_handed_out_again_and_small_ones_are_not_cached() {
        let a = RecyclingAlloc::new(64 << 20);
        let big = Layout::from_size_align(3 << 20, 64).unwrap();
        unsafe {
            let p = a.alloc(big);
            p.write(7);
            a.dealloc(p, big);
            assert_eq!(a.cached_bytes(), 3 << 20);
            let q = a.alloc_zeroed(big);
            assert_eq!(q, p, "the same block comes back");
            assert_eq!(*q, 0, "alloc_zeroed zeroes a reused block");
            assert_eq!(a.cached_bytes(), 0);
            a.dealloc(q, big);
            let small = Layout::from_size_align(1024, 8).unwrap();
            let s = a.alloc(small);
            a.dealloc(s, small);
            assert_eq!(a.cached_bytes(), 3 << 20, "small blocks bypass the cache");
        }
    }

    #[test]
    fn the_cache_stays_within_its_limit_by_evicting_the_oldest() {
        let a = RecyclingAlloc::new(8 << 20);
        let l = Layout::from_size_align(3 << 20, 8).unwrap();
        unsafe {
            let ps = allocated_then_freed(&a, l, 4);
            // 4 x 3 MiB freed into an 8 MiB cache: the two newest stay.
            assert_eq!(a.cached_bytes(), 6 << 20);
            let q = a.alloc(l);
            assert!(q == ps[2] || q == ps[3], "an old block was kept");
            a.dealloc(q, l);
        }
    }

    #[test]
    fn a_request_the_cache_cannot_serve_keeps_in_use_plus_cached_within_the_high_water_mark() {
        let a = RecyclingAlloc::new(64 << 20);
        let small = Layout::from_size_align(1 << 20, 8).unwrap();
        let big = Layout::from_size_align(3 << 20, 8).unwrap();
        unsafe {
            let ps = allocated_then_freed(&a, small, 4);
            assert_eq!(a.cached_bytes(), 4 << 20);
            // 4 MiB were in use at most; 3 MiB that no cached block fits leave room for one
            // cached 1 MiB block: the three oldest go back.
            let q = a.alloc(big);
            assert_eq!(a.cached_bytes(), 1 << 20);
            let r = a.alloc(small);
            assert_eq!(r, ps[3], "the newest block was kept");
            assert_eq!(a.cached_bytes(), 0);
            a.dealloc(q, big);
            a.dealloc(r, small);
        }
    }

    #[test]
    fn making_room_gives_back_the_smallest_blocks_first() {
        let a = RecyclingAlloc::new(256 << 20);
        let big = Layout::from_size_align(64 << 20, 8).unwrap();
        let small = Layout::from_size_align(1 << 20, 8).unwrap();
        let other = Layout::from_size_align(2 << 20, 8).unwrap();
        unsafe {
            // 64 + 1 + 1 MiB in use at once, then all cached (the big block the oldest).
            let (p, q, r) = (a.alloc(big), a.alloc(small), a.alloc(small));
            a.dealloc(p, big);
            a.dealloc(q, small);
            a.dealloc(r, small);
            assert_eq!(a.cached_bytes(), 66 << 20);
            // 2 MiB that no cached block fits: the two 1 MiB blocks go back, the big one stays.
            let s = a.alloc(other);
            assert_eq!(a.cached_bytes(), 64 << 20);
            assert_eq!(a.alloc(big), p, "the big block is handed out again");
            a.dealloc(s, other);
            a.dealloc(p, big);
        }
    }

    #[test]
    fn realloc_keeps_the_contents_across_the_small_large_boundary() {
        let a = RecyclingAlloc::new(64 << 20);
        let l = Layout::from_size_align(1000, 8).unwrap();
        unsafe {
            let p = a.alloc(l);
            for i in 0..1000 {
                p.add(i).write(i as u8);
            }
            let q = a.realloc(p, l, 1 << 20);
            let l2 = Layout::from_size_align(1 << 20, 8).unwrap();
            assert!((0..1000).all(|i| *q.add(i) == i as u8));
            let r = a.realloc(q, l2, 1000);
            assert!((0..1000).all(|i| *r.add(i) == i as u8));
            a.dealloc(r, l);
        }
    }
}
