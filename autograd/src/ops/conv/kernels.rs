//! The three GEMM kernels of a convolution on raw NCHW slices:
//! - `conv_forward`: `y = W * x` (im2col + GEMM), the conv2d forward;
//! - `conv_input_grad`: `dx = W^T * dy` (GEMM + col2im), the conv2d input gradient and the
//!   transposed-conv forward;
//! - `conv_weight_grad`: `dW = dy * col(x)^T`, summed over the batch.
//!
//! Work is cut into bands of output rows. Rayon runs the bands in parallel; each band runs
//! sequential faer GEMMs on chunks small enough to keep the column matrix in L2, in a workspace
//! that rayon's `*_init` hands to every job once, not per chunk. The GEMMs read and write the
//! NCHW planes in place through strided views (a band's rows are `H*W` apart), not copies.

use rayon::prelude::*;

use super::geometry::ConvGeometry;
use super::im2col::{col2im, im2col};
use super::pointwise;
use crate::Float;

/// Bands per image aimed at: enough to balance two phases over the threads.
fn bands_per_image(g: &ConvGeometry) -> usize {
    (4 * rayon::current_num_threads()).div_ceil(g.batch).max(1)
}

/// Rows per parallel task: at most one im2col chunk, and small enough for every thread to work.
fn task_rows(g: &ConvGeometry) -> usize {
    let spread = g.out_hw.0.div_ceil(bands_per_image(g)).max(1);
    g.chunk_rows().min(spread)
}

/// Splits `buf` (planes of `plane` elements, `channels` per image) into one list of row bands
/// per task: `bands[t] = (image, lo, hi)` asks for rows `[lo, hi)` of every plane of that image.
/// Bands of one image must be sorted and disjoint.
fn split_bands<'a, T>(
    buf: &'a mut [T],
    plane: usize,
    channels: usize,
    row_len: usize,
    bands: &[(usize, usize, usize)],
) -> Vec<Vec<&'a mut [T]>> {
    let mut out: Vec<Vec<&mut [T]>> = bands.iter().map(|_| Vec::with_capacity(channels)).collect();
    for (pi, mut rest) in buf.chunks_mut(plane).enumerate() {
        let image = pi / channels;
        let mut consumed = 0;
        for (t, &(b, lo, hi)) in bands.iter().enumerate() {
            if b != image {
                continue;
            }
            assert!(
                lo >= consumed && hi >= lo,
                "row bands overlap: a bug in the caller"
            );
            let (_, tail) = rest.split_at_mut((lo - consumed) * row_len);
            let (band, tail) = tail.split_at_mut((hi - lo) * row_len);
            out[t].push(band);
            rest = tail;
            consumed = hi;
        }
    }
    out
}

/// The rows `[start, start + len)` of `count` consecutive planes of `src` as a (count x len)
/// matrix view with the planes' stride: no copy.
fn plane_rows<T: Float>(
    src: &[T],
    plane: usize,
    count: usize,
    (start, len): (usize, usize),
) -> faer::MatRef<'_, T> {
    let end = start + (count - 1) * plane + len;
    faer::MatRef::from_row_major_slice_with_stride(&src[start..end], count, len, plane)
}

/// The output buffer that the parallel tasks of `conv_forward` fill: each task initialises and
/// then writes its own row band of its own planes, and no two bands overlap.
#[derive(Clone, Copy)]
struct Bands<T>(*mut T);
// SAFETY: the tasks sharing it touch disjoint elements (see `conv_forward`).
unsafe impl<T: Send> Send for Bands<T> {}
unsafe impl<T: Send> Sync for Bands<T> {}

impl<T> Bands<T> {
    /// The start of the buffer (a method, so that closures capture the `Send` wrapper).
    fn base(&self) -> *mut T {
        self.0
    }
}

/// `y = conv(x, w) (+ bias)` for the geometry `g`. Each task runs im2col on a chunk of output
/// rows and lets the GEMM write straight into those rows of the output planes.
pub fn conv_forward<T: Float>(x: &[T], w: &[T], bias: Option<&[T]>, g: &ConvGeometry) -> Vec<T> {
    debug_assert_eq!((x.len(), w.len()), (g.x_len(), g.w_len()));
    if pointwise::is_pointwise(g) {
        return pointwise::forward(x, w, bias, g);
    }
    let (plane, wo) = (g.out_plane(), g.out_hw.1);
    let (kk, cin_g, cout_g) = (g.col_rows(), g.cin_g(), g.cout_g());
    let len = g.y_len();
    let mut y: Vec<T> = Vec::with_capacity(len);
    let bands = Bands(y.as_mut_ptr());
    let tasks = g.row_tasks(task_rows(g));
    tasks
        .par_iter()
        .for_each_init(Vec::new, |col, &(b, r0, r1)| {
            let n = (r1 - r0) * wo;
            col.resize(kk * n, T::ZERO);
            for grp in 0..g.groups {
                let xg = &x[(b * g.c_in + grp * cin_g) * g.in_plane()..][..cin_g * g.in_plane()];
                im2col(col, xg, g, (r0, r1));
                let first = (b * g.c_out + grp * cout_g) * plane + r0 * wo;
                for co in 0..cout_g {
                    let v = bias.map_or(T::ZERO, |bias| bias[grp * cout_g + co]);
                    // SAFETY: rows [r0, r1) of plane (b, grp * cout_g + co) lie inside `y`'s
                    // capacity and belong to this task alone; they are written before being read.
                    let row = unsafe {
                        std::slice::from_raw_parts_mut(
                            bands
                                .base()
                                .add(first + co * plane)
                                .cast::<std::mem::MaybeUninit<T>>(),
                            n,
                        )
                    };
                    row.iter_mut().for_each(|e| {
                        e.write(v);
                    });
                }
                // SAFETY: the view covers exactly the rows just initialised (cout_g rows of n
                // elements, `plane` apart), which no other task touches.
                let dst = unsafe {
                    faer::MatMut::from_raw_parts_mut(
                        bands.base().add(first),
                        cout_g,
                        n,
                        plane as isize,
                        1isize,
                    )
                };
                let wg = faer::MatRef::from_row_major_slice(
                    &w[grp * cout_g * kk..(grp + 1) * cout_g * kk],
                    cout_g,
                    kk,
                );
                let colm = faer::MatRef::from_row_major_slice(&col[..kk * n], kk, n);
                T::gemm_view(dst, wg, colm, T::ONE, true, faer::Par::Seq);
            }
        });
    // SAFETY: the tasks cover every (image, plane, row) once and initialised all of it.
    unsafe { y.set_len(len) };
    y
}

/// `dx = conv^T(dy, w)`: the input gradient of `conv_forward`, also the transposed-conv forward.
pub fn conv_input_grad<T: Float>(dy: &[T], w: &[T], g: &ConvGeometry) -> Vec<T> {
    debug_assert_eq!((dy.len(), w.len()), (g.y_len(), g.w_len()));
    if pointwise::is_pointwise(g) {
        return pointwise::input_grad(dy, w, g);
    }
    let mut dx = vec![T::ZERO; g.x_len()];
    let (wi, wo) = (g.in_hw.1, g.out_hw.1);
    let (kk, cin_g, cout_g) = (g.col_rows(), g.cin_g(), g.cout_g());
    // Bands of output rows scatter into overlapping input rows, so bands run in two phases
    // (even, then odd bands); this many rows make bands two apart disjoint.
    let reach = g.dilation.0 * (g.kernel.0 - 1) + 1;
    let min_rows = reach.div_ceil(g.stride.0);
    let rows = g.out_hw.0.div_ceil(bands_per_image(g)).max(min_rows);
    let chunk = g.chunk_rows().min(rows);
    let tasks = g.row_tasks(rows);
    for phase in 0..2 {
        let mine: Vec<(usize, usize, usize)> = tasks
            .iter()
            .copied()
            .filter(|&(_, r0, _)| (r0 / rows) % 2 == phase)
            .collect();
        let in_bands: Vec<(usize, usize, usize)> = mine
            .iter()
            .map(|&(b, r0, r1)| {
                let (lo, hi) = g.input_rows(r0, r1);
                (b, lo, hi)
            })
            .collect();
        let outs = split_bands(&mut dx, g.in_plane(), g.c_in, wi, &in_bands);
        outs.into_par_iter()
            .zip(&mine)
            .zip(&in_bands)
            .for_each_init(
                Vec::new,
                |dcol, ((mut slices, &(b, r0, r1)), &(_, band_lo, _))| {
                    for c0 in (r0..r1).step_by(chunk) {
                        let c1 = (c0 + chunk).min(r1);
                        let n = (c1 - c0) * wo;
                        dcol.resize(kk * n, T::ZERO);
                        for grp in 0..g.groups {
                            let first = (b * g.c_out + grp * cout_g) * g.out_plane() + c0 * wo;
                            let dyg = plane_rows(dy, g.out_plane(), cout_g, (first, n));
                            let wg = faer::MatRef::from_row_major_slice(
                                &w[grp * cout_g * kk..(grp + 1) * cout_g * kk],
                                cout_g,
                                kk,
                            );
                            let dst =
                                faer::MatMut::from_row_major_slice_mut(&mut dcol[..kk * n], kk, n);
                            T::gemm_view(dst, wg.transpose(), dyg, T::ONE, false, faer::Par::Seq);
                            let planes = &mut slices[grp * cin_g..(grp + 1) * cin_g];
                            col2im(dcol, planes, band_lo, g, (c0, c1));
                        }
                    }
                },
            );
    }
    dx
}

/// `dW = sum over the batch of dy * col(x)^T`: the weight gradient of `conv_forward`.
pub fn conv_weight_grad<T: Float>(x: &[T], dy: &[T], g: &ConvGeometry) -> Vec<T> {
    debug_assert_eq!((x.len(), dy.len()), (g.x_len(), g.y_len()));
    if pointwise::is_pointwise(g) {
        return pointwise::weight_grad(x, dy, g);
    }
    let wo = g.out_hw.1;
    let (kk, cin_g, cout_g) = (g.col_rows(), g.cin_g(), g.cout_g());
    let tasks = g.row_tasks(task_rows(g));
    tasks
        .par_iter()
        .fold(
            || (vec![T::ZERO; g.w_len()], Vec::new()),
            |(mut dw, mut col), &(b, r0, r1)| {
                let n = (r1 - r0) * wo;
                col.resize(kk * n, T::ZERO);
                for grp in 0..g.groups {
                    let xg =
                        &x[(b * g.c_in + grp * cin_g) * g.in_plane()..][..cin_g * g.in_plane()];
                    im2col(&mut col, xg, g, (r0, r1));
                    let first = (b * g.c_out + grp * cout_g) * g.out_plane() + r0 * wo;
                    let dyg = plane_rows(dy, g.out_plane(), cout_g, (first, n));
                    let dwg = faer::MatMut::from_row_major_slice_mut(
                        &mut dw[grp * cout_g * kk..(grp + 1) * cout_g * kk],
                        cout_g,
                        kk,
                    );
                    let colm = faer::MatRef::from_row_major_slice(&col[..kk * n], kk, n);
                    T::gemm_view(dwg, dyg, colm.transpose(), T::ONE, true, faer::Par::Seq);
                }
                (dw, col)
            },
        )
        .map(|(dw, _)| dw)
        .reduce_with(|mut a, b| {
            a.iter_mut().zip(&b).for_each(|(a, b)| *a += *b);
            a
        })
        .unwrap_or_else(|| vec![T::ZERO; g.w_len()])
}

/// The bias gradient: `dy` summed over the batch and the pixels, per channel.
pub fn channel_sums<T: Float>(dy: &[T], batch: usize, channels: usize, plane: usize) -> Vec<T> {
    (0..channels)
        .into_par_iter()
        .map(|c| {
            (0..batch)
                .map(|b| {
                    let p = &dy[(b * channels + c) * plane..(b * channels + c + 1) * plane];
                    p.iter().copied().sum::<T>()
                })
                .sum()
        })
        .collect()
}
