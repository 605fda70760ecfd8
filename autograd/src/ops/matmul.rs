//! Matrix products through faer: (m,k)@(k,n) and batched (b,m,k)@(b,k,n), where either operand
//! may be 2-D (shared by every batch entry), as `torch.matmul` for these ranks.

use rayon::prelude::*;

use crate::tape::record;
use crate::{Error, Float, Result, Tensor};

/// Products at least this large (m*n*k) use faer's own parallel GEMM; smaller ones run
/// sequentially, parallelised across the batch instead.
const PARALLEL_GEMM_MIN: usize = 1 << 18;

/// `c[bi] = op(a[bi]) @ op(b[bi])` for each batch entry, with a stride of 0 meaning "shared".
#[allow(clippy::too_many_arguments)]
pub fn batched_gemm<T: Float>(
    c: &mut [T],
    a: &[T],
    a_t: bool,
    a_stride: usize,
    b: &[T],
    b_t: bool,
    b_stride: usize,
    (batch, m, k, n): (usize, usize, usize, usize),
    accumulate: bool,
) {
    if m * n == 0 {
        return;
    }
    let big = m * n * k >= PARALLEL_GEMM_MIN;
    let one = |ci: &mut [T], bi: usize, par| {
        let ai = &a[bi * a_stride..bi * a_stride + m * k];
        let bb = &b[bi * b_stride..bi * b_stride + k * n];
        T::gemm(ci, ai, a_t, bb, b_t, (m, k, n), T::ONE, accumulate, par);
    };
    if big || batch == 1 {
        let par = if big {
            faer::Par::rayon(0)
        } else {
            faer::Par::Seq
        };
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
    let par = if m * n * k * batch >= PARALLEL_GEMM_MIN {
        faer::Par::rayon(0)
    } else {
        faer::Par::Seq
    };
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
        let mut c = vec![T::ZERO; nb * m * n];
        batched_gemm(
            &mut c,
            self.data(),
            false,
            sa,
            other.data(),
            false,
            sb,
            (nb, m, k, n),
            false,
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
                let mut ga = vec![T::ZERO; a.numel()];
                if sa == 0 {
                    gemm_sum_over_batch(&mut ga, &g, false, b.data(), true, (nb, m, n, k));
                } else {
                    batched_gemm(
                        &mut ga,
                        &g,
                        false,
                        m * n,
                        b.data(),
                        true,
                        sb,
                        (nb, m, n, k),
                        false,
                    );
                }
                ga
            });
            let gb = needs[1].then(|| {
                let mut gb = vec![T::ZERO; b.numel()];
                if sb == 0 {
                    gemm_sum_over_batch(&mut gb, a.data(), true, &g, false, (nb, k, m, n));
                } else {
                    batched_gemm(
                        &mut gb,
                        a.data(),
                        true,
                        sa,
                        &g,
                        false,
                        m * n,
                        (nb, k, m, n),
                        false,
                    );
                }
                gb
            });
            vec![ga, gb]
        })
    }
}
