//! Matrix products through faer: (m,k)@(k,n) and batched (b,m,k)@(b,k,n), where either operand
//! may be 2-D (shared by every batch entry), as `torch.matmul` for these ranks.

use std::mem::MaybeUninit;

use rayon::prelude::*;

use crate::kernels::parallel::{gemm_par, PARALLEL_GEMM_MIN};
use crate::tape::record;
use crate::{Error, Float, Result, Tensor};

/// `c[bi] = op(a[bi]) @ op(b[bi])` (or `+=` when `accumulate`) for each batch entry, with a
/// stride of 0 meaning "shared".
#[allow(clippy::too_many_arguments)]
pub fn batched_gemm<T: Float>(
    c: &mut [T],
    a: &[T],
    a_t: bool,
    a_stride: usize,
    b: &[T],
    b_t: bool,
    b_stride: usize,
    dims: (usize, usize, usize, usize),
    accumulate: bool,
) {
    // SAFETY: `c` is initialised, so whether or not the GEMMs read it, they read values.
    let c = unsafe { &mut *(c as *mut [T] as *mut [MaybeUninit<T>]) };
    gemm_batches(c, (a, a_t, a_stride), (b, b_t, b_stride), dims, accumulate);
}

/// `batched_gemm` into a new buffer, which is not zeroed first: faer's `Accum::Replace` writes
/// every element of its destination without reading it (for a 1024^2 output, zeroing it cost
/// a tenth of a 512^3 product).
pub fn batched_gemm_new<T: Float>(
    a: (&[T], bool, usize),
    b: (&[T], bool, usize),
    (batch, m, k, n): (usize, usize, usize, usize),
) -> Vec<T> {
    let len = batch * m * n;
    if k == 0 {
        return vec![T::ZERO; len];
    }
    let mut c = Vec::with_capacity(len);
    gemm_batches(
        &mut c.spare_capacity_mut()[..len],
        a,
        b,
        (batch, m, k, n),
        false,
    );
    // SAFETY: with `k > 0`, each GEMM wrote its whole (m x n) block, and the blocks cover `c`.
    unsafe { c.set_len(len) };
    c
}

/// The GEMMs of `batched_gemm` on a destination that may be uninitialised when `!accumulate`.
fn gemm_batches<T: Float>(
    c: &mut [MaybeUninit<T>],
    (a, a_t, a_stride): (&[T], bool, usize),
    (b, b_t, b_stride): (&[T], bool, usize),
    (batch, m, k, n): (usize, usize, usize, usize),
    accumulate: bool,
) {
    if m * n == 0 {
        return;
    }
    debug_assert_eq!(c.len(), batch * m * n);
    let big = m * n * k >= PARALLEL_GEMM_MIN;
    let one = |ci: &mut [MaybeUninit<T>], bi: usize, par| {
        let ai = &a[bi * a_stride..bi * a_stride + m * k];
        let bb = &b[bi * b_stride..bi * b_stride + k * n];
        let lhs = if a_t {
            faer::MatRef::from_row_major_slice(ai, k, m).transpose()
        } else {
            faer::MatRef::from_row_major_slice(ai, m, k)
        };
        let rhs = if b_t {
            faer::MatRef::from_row_major_slice(bb, n, k).transpose()
        } else {
            faer::MatRef::from_row_major_slice(bb, k, n)
        };
        // SAFETY: `ci` holds exactly m * n elements, row-major, borrowed mutably for this call;
        // faer only reads it when accumulating, which callers do on initialised memory only.
        let dst = unsafe {
            faer::MatMut::from_raw_parts_mut(ci.as_mut_ptr().cast::<T>(), m, n, n as isize, 1)
        };
        T::gemm_view(dst, lhs, rhs, T::ONE, accumulate, par);
    };
    if big || batch == 1 {
        let par = gemm_par(m * n * k);
        for (bi, ci) in c.chunks_mut(m * n).enumerate() {
            one(ci, bi, par);
        }
    } else {
        c.par_chunks_mut(m * n)
            .enumerate()
            .for_each(|(bi, ci)| one(ci, bi, faer::Par::Seq));
    }
}

/// Sum over the batch of `op(a[bi]) @ op(b[bi])` into one (m x n) matrix: the gradient of a
/// shared 2-D operand.
#[allow(clippy::too_many_arguments)]
fn gemm_sum_over_batch<T: Float>(
    c: &mut [T],
    a: &[T],
    a_t: bool,
    b: &[T],
    b_t: bool,
    (batch, m, k, n): (usize, usize, usize, usize),
) {
    let par = gemm_par(m * n * k * batch);
    for bi in 0..batch {
        let ai = &a[bi * m * k..(bi + 1) * m * k];
        let bb = &b[bi * k * n..(bi + 1) * k * n];
        T::gemm(c, ai, a_t, bb, b_t, (m, k, n), T::ONE, bi > 0, par);
    }
}

impl<T: Float> Tensor<T> {
    /// Matrix product for 2-D and batched 3-D operands.
    pub fn matmul(&self, other: &Tensor<T>) -> Result<Tensor<T>> {
        let mismatch = || Error::ShapeMismatch {
            op: "matmul",
            lhs: self.shape().to_vec(),
            rhs: other.shape().to_vec(),
        };
        let split = |s: &[usize]| -> Option<(Option<usize>, usize, usize)> {
            match *s {
                [r, c] => Some((None, r, c)),
                [b, r, c] => Some((Some(b), r, c)),
                _ => None,
            }
        };
        let (ba, m, k) = split(self.shape()).ok_or_else(mismatch)?;
        let (bb, k2, n) = split(other.shape()).ok_or_else(mismatch)?;
        if k != k2 {
            return Err(mismatch());
        }
        let batch = match (ba, bb) {
            (Some(x), Some(y)) if x != y => return Err(mismatch()),
            (Some(x), _) | (_, Some(x)) => Some(x),
            (None, None) => None,
        };
        let nb = batch.unwrap_or(1);
        let (sa, sb) = (
            if ba.is_some() { m * k } else { 0 },
            if bb.is_some() { k * n } else { 0 },
        );
        let c = batched_gemm_new(
            (self.data(), false, sa),
            (other.data(), false, sb),
            (nb, m, k, n),
        );
        let shape = match batch {
            Some(b) => vec![b, m, n],
            None => vec![m, n],
        };
        let y = Tensor::from_parts(c, shape);
        let (a, b) = (self.detach(), other.detach());
        record("matmul", y, &[self, other], move |g, needs| {
            // dA = dC @ B^T, dB = A^T @ dC, summed over the batch for a shared operand.
            let ga = needs[0].then(|| {
                if sa == 0 {
                    let mut ga = vec![T::ZERO; a.numel()];
                    gemm_sum_over_batch(&mut ga, &g, false, b.data(), true, (nb, m, n, k));
                    ga
                } else {
                    batched_gemm_new((&g, false, m * n), (b.data(), true, sb), (nb, m, n, k))
                }
            });
            let gb = needs[1].then(|| {
                if sb == 0 {
                    let mut gb = vec![T::ZERO; b.numel()];
                    gemm_sum_over_batch(&mut gb, a.data(), true, &g, false, (nb, k, m, n));
                    gb
                } else {
                    batched_gemm_new((a.data(), true, sa), (&g, false, m * n), (nb, k, m, n))
                }
            });
            vec![ga, gb]
        })
    }
}
