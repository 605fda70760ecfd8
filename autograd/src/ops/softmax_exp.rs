//! The exponentials of a softmax row, `row[j] = exp(row[j] - shift)` for `row[j] <= shift`,
//! returning their sum. The random walk evaluates N^2 of them per image, so for f32 this uses
//! a branch-free polynomial that the compiler vectorises (libm's `expf` is a scalar call per
//! element); f64 keeps the exactly rounded libm `exp` that the 1e-12 equivalence tests rely on.

use std::any::TypeId;

use crate::Float;

/// `exp(row - shift)` in place and its sum.
pub fn exp_shifted_sum<T: Float>(row: &mut [T], shift: T) -> T {
    if TypeId::of::<T>() == TypeId::of::<f32>() {
        // SAFETY: `T` is `f32` (same type id), so the slice is reinterpreted as itself.
        let row32 =
            unsafe { std::slice::from_raw_parts_mut(row.as_mut_ptr().cast::<f32>(), row.len()) };
        return T::from_f64(exp_shifted_sum_f32(row32, shift.to_f64() as f32) as f64);
    }
    let mut sum = T::ZERO;
    for v in row.iter_mut() {
        *v = (*v - shift).exp();
        sum += *v;
    }
    sum
}

/// `exp(x)` for `x <= 0` to about 2 ulp: `x = n ln2 + r`, `|r| <= ln2 / 2`, a degree-6
/// Taylor polynomial for `exp(r)`, times `2^n` built in the exponent bits. Below -87 the result
/// would be denormal and is returned as 0 (the random walk flushes denormals anyway).
#[inline(always)]
pub fn exp_nonpositive_f32(x: f32) -> f32 {
    const LOG2E: f32 = std::f32::consts::LOG2_E;
    const LN2_HI: f32 = 0.693_145_75;
    const LN2_LO: f32 = 1.428_606_8e-6;
    // Adding 1.5 * 2^23 rounds to the nearest integer in the low mantissa bits.
    const ROUND: f32 = 12_582_912.0;
    let xc = x.max(-87.0);
    let n = (xc * LOG2E + ROUND) - ROUND;
    let r = (xc - n * LN2_HI) - n * LN2_LO;
    let p = 1.0
        + r * (1.0
            + r * (0.5
                + r * (1.0 / 6.0 + r * (1.0 / 24.0 + r * (1.0 / 120.0 + r * (1.0 / 720.0))))));
    let scale = f32::from_bits(((n as i32 + 127) as u32) << 23);
    if x >= -87.0 {
        p * scale
    } else if x < -87.0 {
        0.0
    } else {
        x // NaN stays NaN
    }
}

fn exp_shifted_sum_f32(row: &mut [f32], shift: f32) -> f32 {
    // Eight partial sums let the additions vectorise too.
    let mut acc = [0.0f32; 8];
    let mut chunks = row.chunks_exact_mut(8);
    for c in &mut chunks {
        for (v, a) in c.iter_mut().zip(acc.iter_mut()) {
            *v = exp_nonpositive_f32(*v - shift);
            *a += *v;
        }
    }
    let mut sum: f32 = acc.iter().sum();
    for v in chunks.into_remainder() {
        *v = exp_nonpositive_f32(*v - shift);
        sum += *v;
    }
    sum
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_f32_polynomial_is_within_a_few_ulp_of_libm() {
        let mut worst = 0.0f64;
        for i in 0..200_000 {
            let x = -(i as f32) * 87.0 / 200_000.0;
            let want = (x as f64).exp();
            let rel = ((exp_nonpositive_f32(x) as f64) - want).abs() / want;
            worst = worst.max(rel);
        }
        assert!(worst < 3e-7, "worst relative error {worst:e}");
        assert_eq!(exp_nonpositive_f32(0.0), 1.0);
        assert_eq!(exp_nonpositive_f32(-100.0), 0.0);
        assert_eq!(exp_nonpositive_f32(f32::NEG_INFINITY), 0.0);
        assert!(exp_nonpositive_f32(f32::NAN).is_nan());
    }

    #[test]
    fn both_element_types_give_the_same_row() {
        let xs: Vec<f64> = (0..37).map(|i| -(i as f64) * 0.7).collect();
        let mut r64 = xs.clone();
        let mut r32: Vec<f32> = xs.iter().map(|&v| v as f32).collect();
        let s64 = exp_shifted_sum(&mut r64, 1.5);
        let s32 = exp_shifted_sum(&mut r32, 1.5f32);
        assert!((s64 - s32 as f64).abs() < 1e-6 * s64);
        for ((a, b), x) in r64.iter().zip(&r32).zip(&xs) {
            assert_eq!(*a, (x - 1.5).exp());
            assert!((a - *b as f64).abs() <= 1e-6 * a);
        }
        let mut nan = [f32::NAN, 0.0];
        assert!(exp_shifted_sum(&mut nan, 0.0).is_nan());
    }
}
