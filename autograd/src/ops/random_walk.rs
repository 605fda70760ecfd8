//! One step of the random walk of the footprint supervision module, in the attention form of
//! the reference code: for Q, K (B, d, N) and V (B, c, N),
//! `A[b,i,j] = softmax_j(sum_e Q[b,e,i] K[b,e,j])` (no scaling) and `O[b,:,i] = sum_j V[b,:,j] A[b,i,j]`.
//! The paper's form `A = softmax(F^T F)`, `V = F`, is the case Q = K = V = F.
//!
//! Query rows are processed in blocks: `S = Q_blk^T K` (rows x N), a row softmax, then
//! `O_blk^T = P V^T`. Backward (with `dO`), per block, uses the softmax identity
//! `dS = P * (dP - delta)`, `dP = dO_blk^T V`, `delta_i = sum_c dO[c,i] O[c,i]`, then
//! `dQ_blk^T = dS K^T`, `dK += Q_blk dS`, `dV += dO_blk P`. Full mode keeps the softmax (one
//! N x N per image, never the logits too); blocked mode keeps one log-sum-exp per row and
//! recomputes each block's softmax in backward (flash-attention style), so memory is O(rows N).

use rayon::prelude::*;

use crate::cpu::denormals::FlushDenormals;
use crate::cpu::wide::wide;
use crate::kernels::max::lane_max;
use crate::kernels::parallel::{gemm_par, PARALLEL_MIN};
use crate::kernels::softmax_exp::exp_shifted_sum;
use crate::kernels::transpose::transpose;
use crate::tape::{needs_grad, record};
use crate::{Error, Float, Result, Tensor};

/// Query rows per block when full mode runs its backward (bounds the dP buffer).
const FULL_BACKWARD_ROWS: usize = 512;
/// Query rows per block of the forward: the block's logits (rows x N) are written, turned into
/// probabilities and multiplied by V while they are still in cache, whatever the mode keeps.
const FORWARD_ROWS: usize = 256;

/// How much the op keeps for backward.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RandomWalkMode {
    /// Store the softmax A (one N x N per image) for backward.
    Full,
    /// Process `rows` query rows at a time and recompute their softmax in backward: memory
    /// O(rows N) instead of O(N^2), at the cost of a second `Q^T K` and exp.
    Blocked { rows: usize },
}

/// Sizes of one `random_walk` call.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RandomWalkShape {
    pub batch: usize,
    /// Feature size d of Q and K.
    pub dim: usize,
    /// Channels c of V.
    pub channels: usize,
    /// Nodes N (pixels).
    pub nodes: usize,
}

/// What the forward keeps for backward, per image.
enum Saved<T> {
    /// The softmax, (B, N, N).
    Probs(Vec<T>),
    /// The log-sum-exp of each softmax row, (B, N), and the block size.
    LogSumExp(Vec<T>, usize),
}

/// `dst (m x n) = op(a) op(b) (+ dst)`.
#[allow(clippy::too_many_arguments)]
fn gemm<T: Float>(
    dst: &mut [T],
    a: &[T],
    a_t: bool,
    b: &[T],
    b_t: bool,
    (m, k, n): (usize, usize, usize),
    accumulate: bool,
) {
    T::gemm(
        dst,
        a,
        a_t,
        b,
        b_t,
        (m, k, n),
        T::ONE,
        accumulate,
        gemm_par(m * k * n),
    );
}

/// Applies `f(row_index, row)` to each row of length `n`, in parallel for large blocks.
fn for_rows<T: Float>(block: &mut [T], n: usize, f: impl Fn(usize, &mut [T]) + Sync) {
    if block.len() >= PARALLEL_MIN {
        block
            .par_chunks_mut(n)
            .enumerate()
            .for_each(|(i, r)| f(i, r));
    } else {
        block.chunks_mut(n).enumerate().for_each(|(i, r)| f(i, r));
    }
}

/// Softmax of one row in place; returns its log-sum-exp.
#[inline(always)]
fn softmax_row<T: Float>(row: &mut [T]) -> T {
    let max = lane_max(row);
    let sum = exp_shifted_sum(row, max);
    let inv = T::ONE / sum;
    row.iter_mut().for_each(|v| *v *= inv);
    max + sum.ln()
}

/// The logits of query rows `rows` of one image: `S = Q_blk^T K`, with `qt` = Q^T (N x d).
fn logits<T: Float>(
    s_blk: &mut [T],
    qt: &[T],
    k: &[T],
    rows: std::ops::Range<usize>,
    s: &RandomWalkShape,
) {
    let (d, n) = (s.dim, s.nodes);
    gemm(
        s_blk,
        &qt[rows.start * d..rows.end * d],
        false,
        k,
        false,
        (rows.len(), d, n),
        false,
    );
}

/// Forward kernel: returns O (B, c, N) and what backward needs (nothing if `keep` is false).
fn forward<T: Float>(
    q: &[T],
    k: &[T],
    v: &[T],
    s: &RandomWalkShape,
    mode: RandomWalkMode,
    keep: bool,
) -> (Vec<T>, Option<Saved<T>>) {
    let (d, c, n) = (s.dim, s.channels, s.nodes);
    let rows = match mode {
        RandomWalkMode::Full => FORWARD_ROWS.min(n),
        RandomWalkMode::Blocked { rows } => rows.min(n),
    };
    let keep_probs = keep && mode == RandomWalkMode::Full;
    let mut probs = if keep_probs {
        vec![T::ZERO; s.batch * n * n]
    } else {
        Vec::new()
    };
    let mut lse = vec![T::ZERO; s.batch * n];
    let mut out = vec![T::ZERO; s.batch * c * n];
    let mut scratch = if keep_probs {
        Vec::new()
    } else {
        vec![T::ZERO; rows * n]
    };
    for b in 0..s.batch {
        let qt = transpose(&q[b * d * n..(b + 1) * d * n], d, n);
        let (kb, vb) = (
            &k[b * d * n..(b + 1) * d * n],
            &v[b * c * n..(b + 1) * c * n],
        );
        let mut ot = vec![T::ZERO; n * c];
        for i0 in (0..n).step_by(rows) {
            let i1 = (i0 + rows).min(n);
            let blk = if keep_probs {
                &mut probs[(b * n + i0) * n..(b * n + i1) * n]
            } else {
                &mut scratch[..(i1 - i0) * n]
            };
            logits(blk, &qt, kb, i0..i1, s);
            let lse_blk = &mut lse[b * n + i0..b * n + i1];
            if blk.len() >= PARALLEL_MIN {
                blk.par_chunks_mut(n)
                    .zip(lse_blk.par_iter_mut())
                    .for_each(|(r, l)| *l = wide!(softmax_row(r)));
            } else {
                blk.chunks_mut(n)
                    .zip(lse_blk.iter_mut())
                    .for_each(|(r, l)| *l = wide!(softmax_row(r)));
            }
            gemm(
                &mut ot[i0 * c..i1 * c],
                blk,
                false,
                vb,
                true,
                (i1 - i0, n, c),
                false,
            );
        }
        out[b * c * n..(b + 1) * c * n].copy_from_slice(&transpose(&ot, n, c));
    }
    let saved = match mode {
        RandomWalkMode::Full => Saved::Probs(probs),
        RandomWalkMode::Blocked { .. } => Saved::LogSumExp(lse, rows),
    };
    (out, keep.then_some(saved))
}

/// Gradients (dQ, dK, dV) from `g` = dO, the inputs, the output O and the saved state.
#[allow(clippy::too_many_arguments)]
fn backward<T: Float>(
    g: &[T],
    q: &[T],
    k: &[T],
    v: &[T],
    o: &[T],
    saved: Saved<T>,
    s: &RandomWalkShape,
) -> (Vec<T>, Vec<T>, Vec<T>) {
    let (d, c, n) = (s.dim, s.channels, s.nodes);
    let rows = match &saved {
        Saved::Probs(_) => FULL_BACKWARD_ROWS.min(n),
        Saved::LogSumExp(_, rows) => *rows,
    };
    let (mut dq, mut dk, mut dv) = (
        vec![T::ZERO; q.len()],
        vec![T::ZERO; k.len()],
        vec![T::ZERO; v.len()],
    );
    let mut p_buf = match &saved {
        Saved::Probs(_) => Vec::new(),
        Saved::LogSumExp(..) => vec![T::ZERO; rows * n],
    };
    let mut dp = vec![T::ZERO; rows * n];
    for b in 0..s.batch {
        let (qb, kb, vb) = (
            &q[b * d * n..(b + 1) * d * n],
            &k[b * d * n..(b + 1) * d * n],
            &v[b * c * n..(b + 1) * c * n],
        );
        let (gb, ob) = (
            &g[b * c * n..(b + 1) * c * n],
            &o[b * c * n..(b + 1) * c * n],
        );
        let qt = transpose(qb, d, n);
        let gt = transpose(gb, c, n);
        let delta: Vec<T> = (0..n)
            .map(|i| (0..c).map(|ch| gb[ch * n + i] * ob[ch * n + i]).sum())
            .collect();
        let mut dqt = vec![T::ZERO; n * d];
        let dkb = &mut dk[b * d * n..(b + 1) * d * n];
        let dvb = &mut dv[b * c * n..(b + 1) * c * n];
        for i0 in (0..n).step_by(rows) {
            let i1 = (i0 + rows).min(n);
            let r = i1 - i0;
            let p: &[T] = match &saved {
                Saved::Probs(a) => &a[(b * n + i0) * n..(b * n + i1) * n],
                Saved::LogSumExp(lse, _) => {
                    let blk = &mut p_buf[..r * n];
                    logits(blk, &qt, kb, i0..i1, s);
                    let lse_blk = &lse[b * n + i0..b * n + i1];
                    for_rows(blk, n, |i, row| {
                        wide!(exp_shifted_sum(row, lse_blk[i]));
                    });
                    blk
                }
            };
            let gt_blk = &gt[i0 * c..i1 * c];
            // dV += dO_blk P
            gemm(dvb, gt_blk, true, p, false, (c, r, n), true);
            // dS = P * (dO_blk^T V - delta)
            let ds = &mut dp[..r * n];
            gemm(ds, gt_blk, false, vb, false, (r, c, n), false);
            for_rows(ds, n, |i, row| {
                let di = delta[i0 + i];
                let prow = &p[i * n..(i + 1) * n];
                wide!(row
                    .iter_mut()
                    .zip(prow)
                    .for_each(|(x, &pv)| *x = pv * (*x - di)));
            });
            gemm(
                &mut dqt[i0 * d..i1 * d],
                ds,
                false,
                kb,
                true,
                (r, n, d),
                false,
            );
            gemm(dkb, &qt[i0 * d..i1 * d], true, ds, false, (d, r, n), true);
        }
        dq[b * d * n..(b + 1) * d * n].copy_from_slice(&transpose(&dqt, n, d));
    }
    (dq, dk, dv)
}

/// Checks the operands of `random_walk` and returns their sizes.
fn random_walk_shape(
    q: &[usize],
    k: &[usize],
    v: &[usize],
    mode: RandomWalkMode,
) -> Result<RandomWalkShape> {
    const OP: &str = "random_walk";
    let (&[b, d, n], &[vb, c, vn]) = (q, v) else {
        return Err(Error::ShapeMismatch {
            op: OP,
            lhs: q.to_vec(),
            rhs: v.to_vec(),
        });
    };
    if k != q {
        return Err(Error::ShapeMismatch {
            op: OP,
            lhs: q.to_vec(),
            rhs: k.to_vec(),
        });
    }
    if vb != b || vn != n {
        return Err(Error::ShapeMismatch {
            op: OP,
            lhs: q.to_vec(),
            rhs: v.to_vec(),
        });
    }
    if d == 0 || n == 0 || c == 0 {
        return Err(Error::InvalidShape {
            op: OP,
            expected: "non-empty Q, K (B, d, N) and V (B, c, N)",
            shape: if c == 0 { v.to_vec() } else { q.to_vec() },
        });
    }
    if mode == (RandomWalkMode::Blocked { rows: 0 }) {
        return Err(Error::invalid(OP, "a block needs at least one row"));
    }
    Ok(RandomWalkShape {
        batch: b,
        dim: d,
        channels: c,
        nodes: n,
    })
}

/// One random-walk step `O[b,:,i] = sum_j V[b,:,j] softmax_j(Q[b,:,i] . K[b,:,j])` for Q, K of
/// shape (B, d, N) and V of shape (B, c, N); returns O (B, c, N). `mode` chooses between storing
/// the softmax (fast backward) and recomputing it block by block (memory O(rows N)).
pub fn random_walk<T: Float>(
    q: &Tensor<T>,
    k: &Tensor<T>,
    v: &Tensor<T>,
    mode: RandomWalkMode,
) -> Result<Tensor<T>> {
    let s = random_walk_shape(q.shape(), k.shape(), v.shape(), mode)?;
    let _ftz = FlushDenormals::new();
    let keep = needs_grad(&[q, k, v]);
    let (out, saved) = forward(q.data(), k.data(), v.data(), &s, mode, keep);
    let y = Tensor::from_parts(out, vec![s.batch, s.channels, s.nodes]);
    let Some(saved) = saved else {
        return Ok(y);
    };
    let (qd, kd, vd, od) = (q.detach(), k.detach(), v.detach(), y.detach());
    record("random_walk", y, &[q, k, v], move |g, needs| {
        let _ftz = FlushDenormals::new();
        let (dq, dk, dv) = backward(&g, qd.data(), kd.data(), vd.data(), od.data(), saved, &s);
        vec![
            needs[0].then_some(dq),
            needs[1].then_some(dk),
            needs[2].then_some(dv),
        ]
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// O straight from the definition with f64 loops.
    fn reference(q: &Tensor<f64>, k: &Tensor<f64>, v: &Tensor<f64>) -> Vec<f64> {
        let (b, d, n) = (q.shape()[0], q.shape()[1], q.shape()[2]);
        let c = v.shape()[1];
        let (q, k, v) = (q.data(), k.data(), v.data());
        let mut out = vec![0.0; b * c * n];
        for bi in 0..b {
            for i in 0..n {
                let logits: Vec<f64> = (0..n)
                    .map(|j| {
                        (0..d)
                            .map(|e| q[(bi * d + e) * n + i] * k[(bi * d + e) * n + j])
                            .sum()
                    })
                    .collect();
                let m = logits.iter().cloned().fold(f64::MIN, f64::max);
                let w: Vec<f64> = logits.iter().map(|l| (l - m).exp()).collect();
                let z: f64 = w.iter().sum();
                for ch in 0..c {
                    out[(bi * c + ch) * n + i] =
                        (0..n).map(|j| v[(bi * c + ch) * n + j] * w[j] / z).sum();
                }
            }
        }
        out
    }

    #[test]
    fn both_modes_match_the_definition() {
        let (b, d, c, n) = (2, 3, 4, 13);
        let q = Tensor::<f64>::normal(&[b, d, n], 0.0, 2.0, 1);
        let k = Tensor::<f64>::normal(&[b, d, n], 0.0, 2.0, 2);
        let v = Tensor::<f64>::normal(&[b, c, n], 0.0, 1.0, 3);
        let want = Tensor::from_vec(reference(&q, &k, &v), &[b, c, n]).unwrap();
        for mode in [
            RandomWalkMode::Full,
            RandomWalkMode::Blocked { rows: 4 },
            RandomWalkMode::Blocked { rows: 100 },
        ] {
            let o = random_walk(&q, &k, &v, mode).unwrap();
            assert!(o.max_abs_diff(&want) < 1e-12, "{mode:?}");
        }
    }

    #[test]
    fn huge_logits_stay_finite_and_pick_the_best_match() {
        // Logits of size ~1e4: the softmax is one-hot on the key most aligned with each query.
        let f = Tensor::<f32>::normal(&[1, 8, 50], 0.0, 40.0, 4);
        let v = Tensor::<f32>::normal(&[1, 3, 50], 0.0, 1.0, 5);
        let o = random_walk(&f, &f, &v, RandomWalkMode::Full).unwrap();
        assert!(o.data().iter().all(|x| x.is_finite()));
        let want = reference(&f.to_f64(), &f.to_f64(), &v.to_f64());
        let err = o
            .to_f64()
            .max_abs_diff(&Tensor::from_vec(want, &[1, 3, 50]).unwrap());
        assert!(err < 1e-4, "{err}");
    }

    #[test]
    fn shapes_and_modes_are_checked() {
        let q = Tensor::<f32>::zeros(&[2, 3, 5]);
        let v = Tensor::<f32>::zeros(&[2, 4, 5]);
        assert_eq!(
            random_walk(&q, &q, &v, RandomWalkMode::Full)
                .unwrap()
                .shape(),
            &[2, 4, 5]
        );
        let bad_k = Tensor::<f32>::zeros(&[2, 2, 5]);
        assert!(matches!(
            random_walk(&q, &bad_k, &v, RandomWalkMode::Full),
            Err(Error::ShapeMismatch { .. })
        ));
        let bad_v = Tensor::<f32>::zeros(&[2, 4, 6]);
        assert!(matches!(
            random_walk(&q, &q, &bad_v, RandomWalkMode::Full),
            Err(Error::ShapeMismatch { .. })
        ));
        assert!(random_walk(&q, &q, &Tensor::zeros(&[4, 5]), RandomWalkMode::Full).is_err());
        assert!(matches!(
            random_walk(&q, &q, &v, RandomWalkMode::Blocked { rows: 0 }),
            Err(Error::InvalidArgument { .. })
        ));
        let empty = Tensor::<f32>::zeros(&[2, 0, 5]);
        assert!(matches!(
            random_walk(&empty, &empty, &v, RandomWalkMode::Full),
            Err(Error::InvalidShape {
                op: "random_walk",
                ..
            })
        ));
    }
}
