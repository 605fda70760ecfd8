//! Peak heap use of the random walk, measured with a counting global allocator: full mode keeps
//! exactly one N x N softmax per image (never the logits as well), and blocked mode runs
//! N = 16384 forward and backward in a small fraction of the 1 GiB one such matrix would take.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use autograd::{random_walk, RandomWalkMode, Tape, Tensor};

struct Counting;

static CURRENT: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);

fn grew(bytes: usize) {
    let now = CURRENT.fetch_add(bytes, Ordering::SeqCst) + bytes;
    PEAK.fetch_max(now, Ordering::SeqCst);
}

// SAFETY: every call is forwarded unchanged to the system allocator; only counters are added.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        grew(layout.size());
        unsafe { System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        CURRENT.fetch_sub(layout.size(), Ordering::SeqCst);
        unsafe { System.dealloc(ptr, layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        CURRENT.fetch_sub(layout.size(), Ordering::SeqCst);
        grew(new_size);
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static ALLOCATOR: Counting = Counting;

/// Peak bytes allocated on top of what was live before, over forward + backward.
fn peak_of_step(b: usize, d: usize, c: usize, n: usize, mode: RandomWalkMode) -> usize {
    let q = Tensor::<f32>::normal(&[b, d, n], 0.0, 0.6, 1);
    let k = Tensor::<f32>::normal(&[b, d, n], 0.0, 0.6, 2);
    let v = Tensor::<f32>::normal(&[b, c, n], 0.0, 1.0, 3);
    let tape = Tape::new();
    let (q, k, v) = (tape.leaf(&q), tape.leaf(&k), tape.leaf(&v));
    let base = CURRENT.load(Ordering::SeqCst);
    PEAK.store(base, Ordering::SeqCst);
    let o = random_walk(&q, &k, &v, mode).unwrap();
    let loss = o.sum().unwrap();
    let grads = tape.backward(&loss).unwrap();
    assert!(grads.get(&q).unwrap().data().iter().all(|g| g.is_finite()));
    PEAK.load(Ordering::SeqCst) - base
}

#[test]
fn full_mode_keeps_one_softmax_and_blocked_mode_fits_n_16384_in_little_memory() {
    // faer's GEMM allocates a large packing buffer on first use (960 MiB of address space on
    // this machine, sized from the reported L3, kept for the process and only touched as
    // needed): warm it up so the measurements see the random walk alone.
    peak_of_step(1, 8, 8, 64, RandomWalkMode::Full);

    // Full mode, B = 2, N = 2048: the softmaxes take 2 * 2048^2 * 4 B = 32 MiB.
    let (b, n) = (2, 2048);
    let probs = b * n * n * 4;
    let peak = peak_of_step(b, 8, 16, n, RandomWalkMode::Full);
    assert!(
        peak >= probs,
        "full mode must keep the softmax: peak {peak} < {probs}"
    );
    assert!(
        peak < probs + probs / 4,
        "full mode keeps more than one N x N per image: peak {peak} B for softmaxes of {probs} B"
    );

    // Blocked mode at N = 16384: one N x N matrix alone would be 1 GiB.
    let n = 16384;
    let peak = peak_of_step(1, 2, 2, n, RandomWalkMode::Blocked { rows: 256 });
    let mib = peak as f64 / (1 << 20) as f64;
    assert!(mib < 64.0, "blocked mode peaked at {mib:.1} MiB");
}
