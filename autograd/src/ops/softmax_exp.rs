//! The exponentials of a softmax row, `row[j] = exp(row[j] - shift)`, returning their sum.
//! The random walk evaluates N^2 of them per image: sixteen partial sums let the loop vectorise at AVX-512's width
//! (with f32's polynomial `exp`, see `expf`).

use crate::Float;

/// `exp(row - shift)` in place and its sum.
#[inline(always)]
pub fn exp_shifted_sum<T: Float>(row: &mut [T], shift: T) -> T {
    let mut acc = [T::ZERO; 16];
    let mut chunks = row.chunks_exact_mut(16);
    for c in &mut chunks {
        for (v, a) in c.iter_mut().zip(acc.iter_mut()) {
            *v = (*v - shift).exp();
            *a += *v;
        }
    }
    let mut sum: T = acc.iter().copied().sum();
    for v in chunks.into_remainder() {
        *v = (*v - shift).exp();
        sum += *v;
    }
    sum
}

#[cfg(test)]
mod tests {
    use super::*;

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
