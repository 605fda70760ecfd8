//! Flush-to-zero (FTZ) and denormals-are-zero (DAZ) for the threads that run kernels.
//!
//! A softmax over large-magnitude affinities writes many float32 denormals (values below
//! ~1.2e-38); every later multiply that touches them takes a microcode assist and can run an
//! order of magnitude slower (PyTorch's random walk: 13x, see docs/method.md §8). Setting FTZ/DAZ
//! treats them as zero instead, which changes results only below the smallest normal number.
//!
//! The floating-point control word is per thread, so it has to be set on the caller and on every
//! worker of the rayon pool (faer's parallel GEMM and our kernels run there). On other
//! architectures than x86_64 every function here is a no-op that reports `false`.

use std::sync::Once;

#[cfg(target_arch = "x86_64")]
mod mxcsr {
    /// MXCSR bit 15: results that would be denormal are flushed to zero.
    const FTZ: u32 = 1 << 15;
    /// MXCSR bit 6: denormal inputs are read as zero.
    const DAZ: u32 = 1 << 6;

    // `_mm_getcsr`/`_mm_setcsr` are deprecated in favour of inline assembly, but they are the
    // plain, portable-to-every-x86_64 way to touch MXCSR (SSE is part of the x86_64 baseline).
    #[allow(deprecated)]
    pub fn get() -> bool {
        // SAFETY: SSE is always available on x86_64; reading MXCSR has no side effect.
        let csr = unsafe { core::arch::x86_64::_mm_getcsr() };
        csr & (FTZ | DAZ) == FTZ | DAZ
    }

    #[allow(deprecated)]
    pub fn set(on: bool) {
        // SAFETY: SSE is always available on x86_64; only the FTZ and DAZ bits are changed,
        // which affect rounding of denormals and nothing else (no exception is unmasked).
        unsafe {
            let csr = core::arch::x86_64::_mm_getcsr();
            let csr = if on {
                csr | FTZ | DAZ
            } else {
                csr & !(FTZ | DAZ)
            };
            core::arch::x86_64::_mm_setcsr(csr);
        }
    }
}

#[cfg(not(target_arch = "x86_64"))]
mod mxcsr {
    pub fn get() -> bool {
        false
    }

    pub fn set(_on: bool) {}
}

/// Whether the current thread flushes denormals (both FTZ and DAZ set).
#[cfg(test)]
pub fn flushes_denormals() -> bool {
    mxcsr::get()
}

/// Turns FTZ/DAZ on or off for the current thread and returns the previous state.
pub fn set_flush_denormals(on: bool) -> bool {
    let was = mxcsr::get();
    mxcsr::set(on);
    was
}

/// Turns FTZ/DAZ on for every thread of the global rayon pool (and leaves it on).
pub fn flush_denormals_on_pool() {
    rayon::broadcast(|_| mxcsr::set(true));
}

/// Whether every thread of the global rayon pool flushes denormals.
#[cfg(test)]
pub fn pool_flushes_denormals() -> bool {
    rayon::broadcast(|_| mxcsr::get()).into_iter().all(|on| on)
}

/// Sets FTZ/DAZ on the pool once per process; kernels that can meet denormals call this.
pub(crate) fn ensure_pool_flushes() {
    static POOL: Once = Once::new();
    POOL.call_once(flush_denormals_on_pool);
}

/// FTZ/DAZ on the current thread for the guard's lifetime (the previous state comes back on
/// drop), and on the rayon pool for good. Kernels hold one while they run.
pub struct FlushDenormals {
    was: bool,
}

impl FlushDenormals {
    pub fn new() -> Self {
        ensure_pool_flushes();
        FlushDenormals {
            was: set_flush_denormals(true),
        }
    }
}

impl Default for FlushDenormals {
    fn default() -> Self {
        Self::new()
    }
}

impl Drop for FlushDenormals {
    fn drop(&mut self) {
        mxcsr::set(self.was);
    }
}

#[cfg(all(test, target_arch = "x86_64"))]
mod tests {
    use super::*;

    /// `a * b` computed at run time (black_box keeps the compiler from folding it).
    fn product(a: f32, b: f32) -> f32 {
        std::hint::black_box(a) * std::hint::black_box(b)
    }

    #[test]
    fn the_guard_flushes_on_this_thread_and_restores_the_previous_state() {
        let before = set_flush_denormals(false);
        assert!(!flushes_denormals());
        // 1e-20 * 1e-20 = 1e-40 is a float32 denormal.
        assert!(product(1e-20, 1e-20) > 0.0);
        {
            let _g = FlushDenormals::new();
            assert!(flushes_denormals());
            assert_eq!(product(1e-20, 1e-20), 0.0);
            // DAZ: a denormal input reads as zero.
            let denormal = f32::from_bits(1);
            assert_eq!(product(denormal, 1e30), 0.0);
        }
        assert!(!flushes_denormals());
        assert!(product(1e-20, 1e-20) > 0.0);
        set_flush_denormals(before);
    }

    #[test]
    fn every_pool_thread_flushes_after_the_first_kernel_guard() {
        drop(FlushDenormals::new());
        assert!(pool_flushes_denormals());
        let products = rayon::broadcast(|_| product(1e-20, 1e-20));
        assert!(products.iter().all(|&p| p == 0.0), "{products:?}");
    }
}
