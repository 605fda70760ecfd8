//! The exponentials of a softmax row, `row[j] = exp(row[j] - shift)`, returning their sum.
//! The random walk evaluates N^2 of them per image: sixteen partial sums (one AVX-512 vector)
//! let the loop vectorise (with f32's polynomial `exp`, see `expf`).

use std::mem::MaybeUninit;

use crate::Float;

/// `exp(row - shift)` in place and its sum.
#[inline(always)]
pub fn exp_shifted_sum<T: Float>(row: &mut [T], shift: T) -> T {
    let n = row.len();
    let p = row.as_mut_ptr();
    // SAFETY: `sum16` passes only `i < n`, inside `row`, which nothing else borrows meanwhile.
    sum16(n, |i| unsafe {
        let e = (*p.add(i) - shift).exp();
        *p.add(i) = e;
        e
    })
}

/// `dst = exp(src - shift)` and its sum, `dst` returned initialised.
#[inline(always)]
pub fn exp_shifted_sum_into<'a, T: Float>(
    src: &[T],
    dst: &'a mut [MaybeUninit<T>],
    shift: T,
) -> (&'a mut [T], T) {
    assert_eq!(src.len(), dst.len());
    let p = dst.as_mut_ptr();
    // SAFETY: `sum16` passes only `i < n`, inside both slices (of equal length).
    let sum = sum16(src.len(), |i| unsafe {
        let e = (*src.get_unchecked(i) - shift).exp();
        (*p.add(i)).write(e);
        e
    });
    // SAFETY: `sum16` called the closure, which wrote `dst[i]`, for every `i < n`.
    (
        unsafe { &mut *(dst as *mut [MaybeUninit<T>] as *mut [T]) },
        sum,
    )
}

/// `f(0) + ... + f(n - 1)`, calling `f` once per index in order, in sixteen partial sums.
#[inline(always)]
fn sum16<T: Float>(n: usize, mut f: impl FnMut(usize) -> T) -> T {
    let mut acc = [T::ZERO; 16];
    let full = n / 16 * 16;
    for c in (0..full).step_by(16) {
        for (l, a) in acc.iter_mut().enumerate() {
            *a += f(c + l);
        }
    }
    let mut sum: T = acc.iter().copied().sum();
    for i in full..n {
        sum += f(i);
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

    #[test]
    fn into_a_buffer_gives_the_in_place_row_and_sum() {
        let xs: Vec<f32> = (0..37).map(|i| (i as f32 * 0.37).sin() * 4.0).collect();
        let mut in_place = xs.clone();
        let s = exp_shifted_sum(&mut in_place, 0.25);
        let mut buf = vec![MaybeUninit::uninit(); xs.len()];
        let (into, s_into) = exp_shifted_sum_into(&xs, &mut buf, 0.25);
        assert_eq!((&*into, s_into), (&in_place[..], s));
    }
}
