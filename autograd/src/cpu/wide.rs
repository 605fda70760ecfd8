//! Loops compiled twice, for AVX2 and for AVX-512, the copy picked at run time.
//!
//! The build targets x86-64-v3 (AVX2 + FMA, 8 f32 lanes) so that it runs on any x86 CPU of the
//! last decade; that is the copy every CPU can run. The compute-bound elementwise loops (`exp`,
//! `ln`, `tanh`, `powf`, softmax) run twice as many lanes per instruction with AVX-512:
//! `wide!(expr)` compiles `expr` (with every `#[inline]` function it calls) a second time with
//! AVX-512 enabled and runs that copy where `isa::has_avx512` allows (the CPU has it and
//! `FOOTPRINTS_MAX_ISA` does not cap it to `avx2`). Each lane computes the same thing at either
//! width, so results do not change.

/// `wide!(expr)` evaluates `expr`, compiled for AVX-512 if the CPU has it and the cap allows.
/// The closure it wraps `expr` in must be inlined into the AVX-512 function for that copy to
/// exist, hence `#[inline(always)]`; so must every function `expr` calls (the f32 polynomials
/// are).
macro_rules! wide {
    ($body:expr) => {
        $crate::cpu::wide::run_wide(
            #[inline(always)]
            || $body,
        )
    };
}
pub(crate) use wide;

/// Runs `body`, compiled for AVX-512 if the CPU has it and the cap allows it (through `wide!`,
/// which makes sure `body` is inlined); else the AVX2 copy.
#[inline(always)]
pub fn run_wide<R>(body: impl FnOnce() -> R) -> R {
    #[cfg(target_arch = "x86_64")]
    if super::isa::has_avx512() {
        // SAFETY: the CPU has AVX-512F (checked just above).
        return unsafe { with_avx512(body) };
    }
    body()
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn with_avx512<R>(body: impl FnOnce() -> R) -> R {
    body()
}

#[cfg(test)]
mod tests {
    use crate::Float;

    #[test]
    #[cfg(target_arch = "x86_64")]
    fn the_wide_copy_computes_the_same_bits() {
        // The f32 polynomials over a sweep of bit patterns (both signs), in the AVX-512 copy
        // and in the plain one: every lane does the same operations, so the results agree.
        // The AVX-512 copy is called directly, so that a run capped to AVX2 tests it too.
        if !crate::cpu::isa::cpu_has_avx512() {
            return;
        }
        let xs: Vec<f32> = (0..u32::MAX).step_by(40_009).map(f32::from_bits).collect();
        #[inline(always)]
        fn all(x: f32) -> [f32; 5] {
            let p = |e| Float::powf(x, e);
            [Float::exp(x), Float::ln(x), Float::tanh(x), p(1.5), p(-0.3)]
        }
        let plain: Vec<[f32; 5]> = xs.iter().map(|&x| all(x)).collect();
        // SAFETY: the CPU has AVX-512F (checked above).
        let wide: Vec<[f32; 5]> = unsafe {
            super::with_avx512(
                #[inline(always)]
                || xs.iter().map(|&x| all(x)).collect(),
            )
        };
        for ((p, w), x) in plain.iter().zip(&wide).zip(&xs) {
            for (a, b) in p.iter().zip(w) {
                assert!(
                    a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan()),
                    "at {x:e}"
                );
            }
        }
    }
}
