//! The im2col + GEMM kernels of a convolution on raw NCHW slices (the input gradient, which
//! also uses them, is in `input_grad.rs`):
//! - `conv_forward`: `y = W * x`, the conv2d forward;
//! - `conv_weight_grad`: `dW = dy * col(x)^T`, summed over the batch;
//! - `conv_forward_and_weight_grad`: both from one im2col, the transposed-conv backward.
//!
//! Work is cut into bands of output rows. Rayon runs the bands in parallel; each band runs
//! sequential faer GEMMs on chunks small enough to keep the column matrix in L2, in a workspace
//! that rayon's `*_init` hands to every job once, not per chunk. The GEMMs read and write the
//! NCHW planes in place through strided views (a band's rows are `H*W` apart), not copies.

use rayon::prelude::*;

use super::direct;
use super::geometry::ConvGeometry;
use super::im2col::im2col;
use super::pointwise;
use crate::Float;

/// Bands per image aimed at: enough to balance two phases over the threads.
pub(super) fn bands_per_image(g: &ConvGeometry) -> usize {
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
pub(super) fn split_bands<'a, T>(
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
pub(super) fn plane_rows<T: Float>(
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
    let pointwise = pointwise::is_pointwise(g);
    if !pointwise || direct::beats_pointwise_gemm(g) {
        if let Some(y) = direct::try_forward(x, w, bias, g) {
            return y;
        }
    }
    if pointwise {
        return pointwise::forward(x, w, bias, g);
    }
    forward_im2col(x, w, bias, g)
}

/// `conv_forward` by im2col + GEMM, whatever the shape and the CPU (the direct kernel's tests
/// compare with it).
pub(super) fn forward_im2col<T: Float>(
    x: &[T],
    w: &[T],
    bias: Option<&[T]>,
    g: &ConvGeometry,
) -> Vec<T> {
    forward_tasks(x, w, bias, None, g).0
}

/// `(conv_forward(x, w), conv_weight_grad(x, dy))` with one im2col of `x` feeding both GEMMs:
/// the backward of a transposed conv, whose input gradient and weight gradient both read the
/// column matrix of the (large) output gradient.
pub fn conv_forward_and_weight_grad<T: Float>(
    x: &[T],
    w: &[T],
    dy: &[T],
    g: &ConvGeometry,
) -> (Vec<T>, Vec<T>) {
    debug_assert_eq!(
        (x.len(), w.len(), dy.len()),
        (g.x_len(), g.w_len(), g.y_len())
    );
    if pointwise::is_pointwise(g) {
        return (
            pointwise::forward(x, w, None, g),
            pointwise::weight_grad(x, dy, g),
        );
    }
    let (y, dw) = forward_tasks(x, w, None, Some(dy), g);
    (y, dw.unwrap_or_else(|| vec![T::ZERO; g.w_len()]))
}

/// The forward's parallel tasks; with `dy`, each chunk's column matrix also feeds the weight
/// gradient `dy * col^T`, summed over the tasks.
fn forward_tasks<T: Float>(
    x: &[T],
    w: &[T],
    bias: Option<&[T]>,
    dy: Option<&[T]>,
    g: &ConvGeometry,
) -> (Vec<T>, Option<Vec<T>>) {
    let kk = g.col_rows();
    let len = g.y_len();
    let mut y: Vec<T> = Vec::with_capacity(len);
    let bands = Bands(y.as_mut_ptr());
    let dw_len = if dy.is_some() { g.w_len() } else { 0 };
    let tasks = g.row_tasks(task_rows(g));
    let dw = tasks
        .par_iter()
        .fold(
            || (vec![T::ZERO; dw_len], Vec::new()),
            |(mut dw, mut col), &(b, r0, r1)| {
                col.resize(kk * (r1 - r0) * g.out_hw.1, T::ZERO);
                for grp in 0..g.groups {
                    let xg = group_planes(x, g, b, grp);
                    im2col(&mut col, xg, g, (r0, r1));
                    // SAFETY: tasks are disjoint row bands of `y`, written once each.
                    unsafe { forward_gemm(bands, &col, w, bias, g, (b, grp), (r0, r1)) };
                    if let Some(dy) = dy {
                        weight_grad_gemm(&mut dw, &col, dy, g, (b, grp), (r0, r1));
                    }
                }
                (dw, col)
            },
        )
        .map(|(dw, _)| dw)
        .reduce_with(add_into);
    // SAFETY: the tasks cover every (image, plane, row) once and initialised all of it.
    unsafe { y.set_len(len) };
    (y, dy.and(dw))
}

/// The `C_in/g` input planes of image `b`, group `grp`.
fn group_planes<'a, T>(x: &'a [T], g: &ConvGeometry, b: usize, grp: usize) -> &'a [T] {
    let cin_g = g.cin_g();
    &x[(b * g.c_in + grp * cin_g) * g.in_plane()..][..cin_g * g.in_plane()]
}

/// The weights of group `grp` as a `(C_out/g x taps)` matrix.
fn group_weights<'a, T: Float>(w: &'a [T], g: &ConvGeometry, grp: usize) -> faer::MatRef<'a, T> {
    let (kk, cout_g) = (g.col_rows(), g.cout_g());
    faer::MatRef::from_row_major_slice(&w[grp * cout_g * kk..(grp + 1) * cout_g * kk], cout_g, kk)
}

/// Initialises output rows `[r0, r1)` of the planes of group `grp` of image `b` with the bias and
/// adds `W_g @ col` to them, written in place through a strided view.
///
/// # Safety
/// No other thread may touch those rows of `y` meanwhile.
unsafe fn forward_gemm<T: Float>(
    y: Bands<T>,
    col: &[T],
    w: &[T],
    bias: Option<&[T]>,
    g: &ConvGeometry,
    (b, grp): (usize, usize),
    (r0, r1): (usize, usize),
) {
    let (plane, wo, kk, cout_g) = (g.out_plane(), g.out_hw.1, g.col_rows(), g.cout_g());
    let n = (r1 - r0) * wo;
    let first = (b * g.c_out + grp * cout_g) * plane + r0 * wo;
    for co in 0..cout_g {
        let v = bias.map_or(T::ZERO, |bias| bias[grp * cout_g + co]);
        // SAFETY: rows [r0, r1) of plane (b, grp * cout_g + co) lie inside `y`'s capacity and
        // belong to the caller alone; they are written before being read.
        let row = unsafe {
            std::slice::from_raw_parts_mut(
                y.base()
                    .add(first + co * plane)
                    .cast::<std::mem::MaybeUninit<T>>(),
                n,
            )
        };
        row.iter_mut().for_each(|e| {
            e.write(v);
        });
    }
    // SAFETY: the view covers exactly the rows just initialised (cout_g rows of n elements,
    // `plane` apart), which no other thread touches.
    let dst = unsafe {
        faer::MatMut::from_raw_parts_mut(y.base().add(first), cout_g, n, plane as isize, 1isize)
    };
    let colm = faer::MatRef::from_row_major_slice(&col[..kk * n], kk, n);
    T::gemm_view(
        dst,
        group_weights(w, g, grp),
        colm,
        T::ONE,
        true,
        faer::Par::Seq,
    );
}

/// `dW_g += dy_rows * col^T` for output rows `[r0, r1)` of group `grp` of image `b`.
fn weight_grad_gemm<T: Float>(
    dw: &mut [T],
    col: &[T],
    dy: &[T],
    g: &ConvGeometry,
    (b, grp): (usize, usize),
    (r0, r1): (usize, usize),
) {
    let (wo, kk, cout_g) = (g.out_hw.1, g.col_rows(), g.cout_g());
    let n = (r1 - r0) * wo;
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

fn add_into<T: Float>(mut a: Vec<T>, b: Vec<T>) -> Vec<T> {
    a.iter_mut().zip(&b).for_each(|(a, b)| *a += *b);
    a
}

/// `dW = sum over the batch of dy * col(x)^T`: the weight gradient of `conv_forward`.
pub fn conv_weight_grad<T: Float>(x: &[T], dy: &[T], g: &ConvGeometry) -> Vec<T> {
    debug_assert_eq!((x.len(), dy.len()), (g.x_len(), g.y_len()));
    if pointwise::is_pointwise(g) {
        return pointwise::weight_grad(x, dy, g);
    }
    let kk = g.col_rows();
    let tasks = g.row_tasks(task_rows(g));
    tasks
        .par_iter()
        .fold(
            || (vec![T::ZERO; g.w_len()], Vec::new()),
            |(mut dw, mut col), &(b, r0, r1)| {
                col.resize(kk * (r1 - r0) * g.out_hw.1, T::ZERO);
                for grp in 0..g.groups {
                    im2col(&mut col, group_planes(x, g, b, grp), g, (r0, r1));
                    weight_grad_gemm(&mut dw, &col, dy, g, (b, grp), (r0, r1));
                }
                (dw, col)
            },
        )
        .map(|(dw, _)| dw)
        .reduce_with(add_into)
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
