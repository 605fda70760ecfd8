//! The max of a slice with NaN winning, as PyTorch's: the row max of softmax, the random walk
//! and the max reduction.

use crate::Float;

/// `max(a, b)` where a NaN in `b` wins (a NaN in `a` stays, as `b > NaN` is false).
pub(crate) fn max_nan<T: Float>(a: T, b: T) -> T {
    if b > a || b.is_nan() {
        b
    } else {
        a
    }
}

/// The max of a non-empty slice with 16 independent lanes, so the compiler can vectorise it:
/// a plain compare-and-select per lane, and NaNs counted aside (a NaN anywhere wins).
#[inline(always)]
pub(crate) fn lane_max<T: Float>(x: &[T]) -> T {
    const LANES: usize = 16;
    let mut acc = [x[0]; LANES];
    let mut nan = [false; LANES];
    let mut chunks = x.chunks_exact(LANES);
    for c in &mut chunks {
        for i in 0..LANES {
            let v = c[i];
            acc[i] = if v > acc[i] { v } else { acc[i] };
            nan[i] |= v.is_nan();
        }
    }
    if nan.contains(&true) {
        return T::from_f64(f64::NAN);
    }
    let lanes = acc.iter().fold(x[0], |m, &v| max_nan(m, v));
    chunks.remainder().iter().fold(lanes, |m, &v| max_nan(m, v))
}
