//! Transposes in tiles, so that the source is read and the output written in contiguous runs
//! (a plain strided gather touches a new cache line per element): the one transpose of the
//! crate, behind `permute` and the random walk's operand layouts.

use std::mem::MaybeUninit;

use rayon::prelude::*;

use crate::kernels::parallel::PARALLEL_MIN;
use crate::kernels::transpose_block::try_tile_out;
use crate::Float;

/// The (cols x rows) transpose of a row-major (rows x cols) matrix.
pub(crate) fn transpose<T: Float>(src: &[T], rows: usize, cols: usize) -> Vec<T> {
    debug_assert_eq!(src.len(), rows * cols);
    // Output row `j` is source column `j`: element `i` of it sits `cols` apart in the source.
    transpose_slabs(src, 1, (cols, rows), cols, |_| 0)
}

/// `slabs` independent 2-D transposes: slab `s` of the output is `rows x cols` with
/// `out[s][i * cols + j] = src[base(s) + i + j * step]`, in parallel over bands of output rows.
pub(crate) fn transpose_slabs<T: Float>(
    src: &[T],
    slabs: usize,
    (rows, cols): (usize, usize),
    step: usize,
    base: impl Fn(usize) -> usize + Sync,
) -> Vec<T> {
    let (slab, len) = (rows * cols, slabs * rows * cols);
    let mut out = Vec::with_capacity(len);
    if len == 0 {
        return out;
    }
    let bands: Vec<(usize, usize, &mut [MaybeUninit<T>])> = out.spare_capacity_mut()[..len]
        .chunks_mut(slab)
        .enumerate()
        .flat_map(|(s, slab)| {
            slab.chunks_mut(TILE * cols)
                .enumerate()
                .map(move |(b, band)| (s, b * TILE, band))
        })
        .collect();
    let run = |(s, i0, band): (usize, usize, &mut [MaybeUninit<T>])| {
        transpose_band(&src[base(s)..], band, i0, cols, step)
    };
    if len >= PARALLEL_MIN {
        bands.into_par_iter().for_each(run);
    } else {
        bands.into_iter().for_each(run);
    }
    // SAFETY: the bands cover every slab, and `transpose_band` writes every element of its band.
    unsafe { out.set_len(len) };
    out
}

/// Side of the square tiles of a transpose. A tile (256 KiB of f32) lives in L2; what counts
/// is the length of the runs it lets both sides stream: 1 KiB read from each source row and
/// written to each output row per visit, which the prefetchers follow (64-wide tiles, within
/// L1, ran at 0.27-0.35 of copy speed over 16 MiB, these at 0.37-0.39).
const TILE: usize = 256;

/// Output rows `i0..i0 + band.len() / cols` of a transpose, through a local tile: the source is
/// read and the output written in contiguous runs (writing column by column would revisit lines
/// a power-of-two stride apart, which map to one cache set and evict each other).
fn transpose_band<T: Float>(
    src: &[T],
    band: &mut [MaybeUninit<T>],
    i0: usize,
    cols: usize,
    step: usize,
) {
    let h = band.len() / cols;
    // On the heap: 256 KiB (512 KiB for f64) would crowd a worker thread's stack.
    let mut tile = vec![T::ZERO; TILE * TILE];
    for j0 in (0..cols).step_by(TILE) {
        let w = TILE.min(cols - j0);
        for jj in 0..w {
            let at = i0 + (j0 + jj) * step;
            tile[jj * TILE..jj * TILE + h].copy_from_slice(&src[at..at + h]);
        }
        if try_tile_out(&tile, TILE, (h, w), &mut band[j0..], cols) {
            continue;
        }
        for i in 0..h {
            let row = &mut band[i * cols + j0..i * cols + j0 + w];
            for (jj, o) in row.iter_mut().enumerate() {
                o.write(tile[jj * TILE + i]);
            }
        }
    }
}
