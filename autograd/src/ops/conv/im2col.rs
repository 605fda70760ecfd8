//! im2col and its adjoint col2im for a chunk of output rows of one group.
//!
//! The column matrix of output rows `[r0, r1)` has one row per tap `(ci, ki, kj)` (in the
//! weight's memory order) and one column per output pixel of the chunk, so the conv of the
//! chunk is `W_group (C_out/g x taps) @ col (taps x pixels)`.

use super::geometry::ConvGeometry;
use crate::Float;

/// The output columns `[lo, hi)` whose tap at kernel column offset `tap_off` (= kj * dilation)
/// lands inside the input row of width `len` (the others read padding).
fn valid_cols(
    out_len: usize,
    tap_off: usize,
    pad: usize,
    stride: usize,
    len: usize,
) -> (usize, usize) {
    // ow * stride + tap_off - pad must lie in [0, len).
    let lo = pad.saturating_sub(tap_off).div_ceil(stride);
    let hi = if len + pad > tap_off {
        ((len - 1 + pad - tap_off) / stride + 1).min(out_len)
    } else {
        0
    };
    (lo.min(hi), hi)
}

/// The input row read by output row `oh` at kernel row `ki`, if it is not padding.
fn input_row(g: &ConvGeometry, oh: usize, ki: usize) -> Option<usize> {
    let ih = (oh * g.stride.0 + ki * g.dilation.0).checked_sub(g.padding.0)?;
    (ih < g.in_hw.0).then_some(ih)
}

/// Fills `col` (`col_rows` x `(r1 - r0) * W_out`) from the `C_in/g` input planes `x` of one
/// image and group.
pub fn im2col<T: Float>(col: &mut [T], x: &[T], g: &ConvGeometry, (r0, r1): (usize, usize)) {
    let (kh, kw) = g.kernel;
    let wi = g.in_hw.1;
    let wo = g.out_hw.1;
    let (sw, pw, dw) = (g.stride.1, g.padding.1, g.dilation.1);
    let n = (r1 - r0) * wo;
    for ci in 0..g.cin_g() {
        let plane = &x[ci * g.in_plane()..(ci + 1) * g.in_plane()];
        for ki in 0..kh {
            for kj in 0..kw {
                let row = &mut col[((ci * kh + ki) * kw + kj) * n..][..n];
                let (lo, hi) = valid_cols(wo, kj * dw, pw, sw, wi);
                for (seg, oh) in row.chunks_exact_mut(wo).zip(r0..r1) {
                    let Some(ih) = input_row(g, oh, ki) else {
                        seg.fill(T::ZERO);
                        continue;
                    };
                    let src = &plane[ih * wi..(ih + 1) * wi];
                    seg[..lo].fill(T::ZERO);
                    seg[hi..].fill(T::ZERO);
                    if lo == hi {
                        continue;
                    }
                    let first = lo * sw + kj * dw - pw;
                    match sw {
                        1 => seg[lo..hi].copy_from_slice(&src[first..first + hi - lo]),
                        // A constant stride lets the compiler vectorise the gather.
                        2 => gather_strided::<T, 2>(&mut seg[lo..hi], &src[first..]),
                        _ => {
                            for (o, i) in seg[lo..hi].iter_mut().zip((first..).step_by(sw)) {
                                *o = src[i];
                            }
                        }
                    }
                }
            }
        }
    }
}

/// `dst[j] = src[j * S]`. Written over whole chunks of `S`, which the compiler turns into
/// vector shuffles: the indexed loop it kept scalar took 10 times as long (520 against 43 ns
/// for a 320-value row of stride 2 on the EPYC).
#[inline]
pub(super) fn gather_strided<T: Float, const S: usize>(dst: &mut [T], src: &[T]) {
    let src = &src[..(dst.len() - 1) * S + 1];
    let whole = src.len() / S;
    let (head, last) = dst.split_at_mut(whole);
    for (o, chunk) in head.iter_mut().zip(src.chunks_exact(S)) {
        *o = chunk[0];
    }
    for (j, o) in last.iter_mut().enumerate() {
        *o = src[(whole + j) * S];
    }
}

/// Adds the column matrix `col` of output rows `[r0, r1)` back onto the input planes it was
/// read from: `planes[ci]` holds input rows `[band_lo, ...)` of input channel `ci` of the group.
pub fn col2im<T: Float>(
    col: &[T],
    planes: &mut [&mut [T]],
    band_lo: usize,
    g: &ConvGeometry,
    (r0, r1): (usize, usize),
) {
    let (kh, kw) = g.kernel;
    let wi = g.in_hw.1;
    let wo = g.out_hw.1;
    let (sw, pw, dw) = (g.stride.1, g.padding.1, g.dilation.1);
    let n = (r1 - r0) * wo;
    for (ci, plane) in planes.iter_mut().enumerate() {
        for ki in 0..kh {
            for kj in 0..kw {
                let row = &col[((ci * kh + ki) * kw + kj) * n..][..n];
                let (lo, hi) = valid_cols(wo, kj * dw, pw, sw, wi);
                if lo == hi {
                    continue;
                }
                for (seg, oh) in row.chunks_exact(wo).zip(r0..r1) {
                    let Some(ih) = input_row(g, oh, ki) else {
                        continue;
                    };
                    let dst = &mut plane[(ih - band_lo) * wi..(ih - band_lo + 1) * wi];
                    let first = lo * sw + kj * dw - pw;
                    if sw == 1 {
                        for (d, s) in dst[first..first + hi - lo].iter_mut().zip(&seg[lo..hi]) {
                            *d += *s;
                        }
                    } else {
                        for (s, i) in seg[lo..hi].iter().zip((first..).step_by(sw)) {
                            dst[i] += *s;
                        }
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gather_strided_takes_every_s_th_value() {
        let src: Vec<f64> = (0..40).map(f64::from).collect();
        for n in 1..14 {
            let mut two = vec![-1.0; n];
            gather_strided::<f64, 2>(&mut two, &src[1..]);
            assert_eq!(two, (0..n).map(|j| (1 + 2 * j) as f64).collect::<Vec<_>>());
            let mut three = vec![-1.0; n];
            gather_strided::<f64, 3>(&mut three, &src[..(n - 1) * 3 + 1]);
            assert_eq!(three, (0..n).map(|j| (3 * j) as f64).collect::<Vec<_>>());
        }
    }

    #[test]
    fn valid_cols_keeps_exactly_the_taps_inside_the_row() {
        for (out_len, off, pad, stride, len) in [(5, 0, 1, 1, 5), (3, 2, 1, 2, 6), (4, 4, 0, 1, 3)]
        {
            let (lo, hi) = valid_cols(out_len, off, pad, stride, len);
            for ow in 0..out_len {
                let i = (ow * stride + off) as isize - pad as isize;
                let inside = i >= 0 && (i as usize) < len;
                assert_eq!(
                    inside,
                    (lo..hi).contains(&ow),
                    "ow {ow} of {out_len}, {off} {pad} {stride} {len}"
                );
            }
        }
    }
}
