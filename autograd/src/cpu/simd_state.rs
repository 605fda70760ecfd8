//! Clearing the upper halves of the vector registers after a faer GEMM.
//!
//! faer's AVX-512 kernels can return with the upper register halves "dirty" (no `vzeroupper`).
//! Until something clears them, every legacy-SSE instruction on that thread, which is what our
//! own scalar and auto-vectorised code compiles to without `-C target-cpu`, pays a state
//! transition: measured on this machine, an `exp` loop after a GEMM ran 26-50x slower on the
//! thread that ran the GEMM (the calling thread, and any rayon worker that took part).

/// Clears the upper vector state of the current thread (`vzeroupper`); no-op without AVX.
pub fn clear_upper_vector_state() {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx") {
        // SAFETY: AVX is available (checked above); `vzeroupper` only zeroes bits 128 and up of
        // the vector registers, which no live Rust value holds across this call (the compiler
        // treats the asm as clobbering nothing it relies on: registers are caller-saved).
        unsafe {
            std::arch::asm!("vzeroupper", out("xmm0") _, out("xmm1") _, out("xmm2") _, out("xmm3") _, out("xmm4") _, out("xmm5") _, out("xmm6") _, out("xmm7") _, out("xmm8") _, out("xmm9") _, out("xmm10") _, out("xmm11") _, out("xmm12") _, out("xmm13") _, out("xmm14") _, out("xmm15") _)
        };
    }
}

/// Called after every GEMM: clears the calling thread, and every pool thread if the GEMM ran
/// in parallel.
pub(crate) fn after_gemm(par: faer::Par) {
    clear_upper_vector_state();
    if matches!(par, faer::Par::Rayon(_)) {
        rayon::broadcast(|_| clear_upper_vector_state());
    }
}
