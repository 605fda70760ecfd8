//! The in-cache step of the f32 transpose in 8 x 8 blocks held in AVX registers: 8 row loads,
//! 24 shuffles and 8 row stores per 64 values, where the element-by-element gather takes 64
//! loads and 64 stores. Other element types, and builds without AVX, keep the gather of
//! `transpose::transpose_band`.

use std::mem::MaybeUninit;

use crate::Float;

/// `out[i * cols + jj] = tile[jj * stride + i]` for `i < h`, `jj < w` (a tile's columns
/// written as rows of the output), by 8 x 8 blocks and the ragged edges one value at a time,
/// when `T` is f32 and the build has AVX; returns false, having written nothing, otherwise.
pub fn try_tile_out<T: Float>(
    tile: &[T],
    stride: usize,
    (h, w): (usize, usize),
    out: &mut [MaybeUninit<T>],
    cols: usize,
) -> bool {
    #[cfg(all(target_arch = "x86_64", target_feature = "avx"))]
    if let (Some(tile), Some(out)) = (T::as_f32(tile), T::as_f32_uninit(out)) {
        tile_out_f32(tile, stride, (h, w), out, cols);
        return true;
    }
    let _ = (tile, stride, h, w, out, cols);
    false
}

#[cfg(all(target_arch = "x86_64", target_feature = "avx"))]
fn tile_out_f32(
    tile: &[f32],
    stride: usize,
    (h, w): (usize, usize),
    out: &mut [MaybeUninit<f32>],
    cols: usize,
) {
    if h == 0 || w == 0 {
        return;
    }
    assert!((w - 1) * stride + h <= tile.len() && (h - 1) * cols + w <= out.len());
    let (tile, out) = (tile.as_ptr(), out.as_mut_ptr().cast::<f32>());
    let (full_i, full_j) = (h / 8 * 8, w / 8 * 8);
    // Row blocks outside: each output row's whole run is written before the next 8 rows, so
    // its cache lines are filled while they are still in L1.
    for i in (0..full_i).step_by(8) {
        for jj in (0..full_j).step_by(8) {
            // SAFETY: columns jj..jj+8 <= w and rows i..i+8 <= h are inside both buffers by
            // the assertion above.
            unsafe {
                block8(
                    tile.add(jj * stride + i),
                    stride,
                    out.add(i * cols + jj),
                    cols,
                )
            };
        }
    }
    let edge = |i: usize, jj: usize| {
        // SAFETY: i < h and jj < w, inside both buffers by the assertion above.
        unsafe { out.add(i * cols + jj).write(*tile.add(jj * stride + i)) }
    };
    for i in 0..h {
        let from = if i < full_i { full_j } else { 0 };
        (from..w).for_each(|jj| edge(i, jj));
    }
}

/// `out[l * out_stride + k] = src[k * src_stride + l]` for `k, l < 8`.
///
/// # Safety
/// The 8 rows of 8 elements at `src` (`src_stride` apart) must be readable and those at `out`
/// (`out_stride` apart) writable.
#[cfg(all(target_arch = "x86_64", target_feature = "avx"))]
#[inline(always)]
unsafe fn block8(src: *const f32, src_stride: usize, out: *mut f32, out_stride: usize) {
    use std::arch::x86_64::*;
    // SAFETY: the caller's contract covers every load and store; the shuffles are AVX, which
    // the build targets.
    unsafe {
        let r: [__m256; 8] = std::array::from_fn(|k| _mm256_loadu_ps(src.add(k * src_stride)));
        // Pairs of rows interleaved: t[2m] holds (r[2m][0], r[2m+1][0], r[2m][1], r[2m+1][1])
        // in its lower 128 bits and the same of elements 4, 5 in its upper; t[2m+1] elements
        // 2, 3 and 6, 7.
        let t: [__m256; 8] = std::array::from_fn(|q| {
            let (a, b) = (r[q / 2 * 2], r[q / 2 * 2 + 1]);
            if q % 2 == 0 {
                _mm256_unpacklo_ps(a, b)
            } else {
                _mm256_unpackhi_ps(a, b)
            }
        });
        // Quads of rows: s[4h + c] holds column c (lower half) and c + 4 (upper half) of rows
        // 4h..4h+4.
        let s: [__m256; 8] = std::array::from_fn(|q| {
            let (h, c) = (q / 4, q % 4);
            let (a, b) = (t[4 * h + c / 2], t[4 * h + 2 + c / 2]);
            if c % 2 == 0 {
                _mm256_shuffle_ps::<0x44>(a, b)
            } else {
                _mm256_shuffle_ps::<0xee>(a, b)
            }
        });
        // Column l of the block from the lower halves (l < 4) or upper halves of both quads.
        for l in 0..4 {
            let (lo, hi) = (s[l], s[4 + l]);
            _mm256_storeu_ps(
                out.add(l * out_stride),
                _mm256_permute2f128_ps::<0x20>(lo, hi),
            );
            _mm256_storeu_ps(
                out.add((l + 4) * out_stride),
                _mm256_permute2f128_ps::<0x31>(lo, hi),
            );
        }
    }
}
