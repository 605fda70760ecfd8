//! batch_norm2d over NCHW: per-channel statistics over batch and pixels, an optional affine
//! `gamma`/`beta`, and an analytic backward (not composed from tape ops).
//!
//! Training normalises with the one-pass biased variance `E[x^2] - E[x]^2` (accumulated in f64),
//! as the FtFoot reference's SyncBatchNorm does; the caller updates its running statistics with
//! `update_running_stats`, choosing the biased variance (the reference) or the unbiased one
//! (`torch.nn.BatchNorm2d`).

use std::mem::MaybeUninit;

use rayon::prelude::*;

use crate::ops::conv::nchw;
use crate::tape::{needs_grad, record};
use crate::{Error, Float, Result, Tensor};

/// Which statistics normalise the input.
#[derive(Clone, Copy, Debug)]
pub enum BatchNormMode<'a, T> {
    /// The statistics of this batch; they are returned so the caller can track them.
    Train { eps: f64 },
    /// Fixed running statistics, one value per channel.
    Eval {
        running_mean: &'a [T],
        running_var: &'a [T],
        eps: f64,
    },
}

/// Per-channel statistics of one training batch.
#[derive(Clone, Debug, PartialEq)]
pub struct BatchStats<T> {
    pub mean: Vec<T>,
    pub var_biased: Vec<T>,
    pub var_unbiased: Vec<T>,
}

/// `running = (1 - momentum) * running + momentum * batch`, with the biased or the unbiased
/// batch variance for the running variance.
pub fn update_running_stats<T: Float>(
    running_mean: &mut [T],
    running_var: &mut [T],
    stats: &BatchStats<T>,
    momentum: f64,
    unbiased: bool,
) {
    assert_eq!(
        running_mean.len(),
        stats.mean.len(),
        "running mean has the wrong channel count"
    );
    assert_eq!(
        running_var.len(),
        stats.mean.len(),
        "running var has the wrong channel count"
    );
    let var = if unbiased {
        &stats.var_unbiased
    } else {
        &stats.var_biased
    };
    let (m, keep) = (T::from_f64(momentum), T::from_f64(1.0 - momentum));
    for (r, v) in running_mean.iter_mut().zip(&stats.mean) {
        *r = keep * *r + m * *v;
    }
    for (r, v) in running_var.iter_mut().zip(var) {
        *r = keep * *r + m * *v;
    }
}

/// Per-channel `(mean, biased variance)` of `x` over batch and pixels, in f64. The sums are
/// taken around a pivot (the channel's first value), so that a mean far from zero does not
/// cancel the variance's digits away.
fn channel_moments<T: Float>(x: &[T], [b, c, h, w]: [usize; 4]) -> Vec<(f64, f64)> {
    let plane = h * w;
    let n = (b * plane) as f64;
    (0..c)
        .into_par_iter()
        .map(|ch| {
            let pivot = x[ch * plane];
            let (s, q) = (0..b)
                .map(|bi| {
                    let p = &x[(bi * c + ch) * plane..(bi * c + ch + 1) * plane];
                    lane_sums(p.len(), |i| {
                        let v = p[i] - pivot;
                        (v, v * v)
                    })
                })
                .fold((0.0, 0.0), |(s, q), (a, b)| (s + a, q + b));
            let shift = s / n;
            (pivot.to_f64() + shift, (q / n - shift * shift).max(0.0))
        })
        .collect()
}

/// Per-channel `(sum dy, sum dy * xhat)`, in f64.
fn grad_moments<T: Float>(
    x: &[T],
    dy: &[T],
    mean: &[T],
    invstd: &[T],
    dims: [usize; 4],
) -> Vec<(f64, f64)> {
    let [b, c, h, w] = dims;
    let plane = h * w;
    (0..c)
        .into_par_iter()
        .map(|ch| {
            let (m, is) = (mean[ch], invstd[ch]);
            (0..b)
                .map(|bi| {
                    let r = (bi * c + ch) * plane..(bi * c + ch + 1) * plane;
                    let (x, g) = (&x[r.clone()], &dy[r]);
                    lane_sums(x.len(), |i| (g[i], g[i] * (x[i] - m) * is))
                })
                .fold((0.0, 0.0), |(s, q), (a, b)| (s + a, q + b))
        })
        .collect()
}

/// The two sums of `f(i)` over `i < len`, vectorisable: eight lanes of partial sums in `T`
/// over blocks of 512 elements (short enough to keep f32 rounding small), the blocks added in f64.
fn lane_sums<T: Float>(len: usize, f: impl Fn(usize) -> (T, T)) -> (f64, f64) {
    const LANES: usize = 8;
    const BLOCK: usize = 512;
    let (mut s, mut q) = (0.0, 0.0);
    for start in (0..len).step_by(BLOCK) {
        let end = (start + BLOCK).min(len);
        let (mut ls, mut lq) = ([T::ZERO; LANES], [T::ZERO; LANES]);
        let full = start + (end - start) / LANES * LANES;
        for i0 in (start..full).step_by(LANES) {
            for l in 0..LANES {
                let (a, b) = f(i0 + l);
                ls[l] += a;
                lq[l] += b;
            }
        }
        for i in full..end {
            let (a, b) = f(i);
            ls[0] += a;
            lq[0] += b;
        }
        s += ls.iter().map(|v| v.to_f64()).sum::<f64>();
        q += lq.iter().map(|v| v.to_f64()).sum::<f64>();
    }
    (s, q)
}

/// A new buffer with `f(channel, x_plane, out_plane)` run on every plane in parallel.
///
/// # Safety
/// `f` must write the whole output plane (it is not zeroed first).
unsafe fn map_planes<T: Float>(
    x: &[T],
    channels: usize,
    plane: usize,
    f: impl Fn(usize, &[T], &mut [MaybeUninit<T>]) + Sync,
) -> Vec<T> {
    let mut out = Vec::with_capacity(x.len());
    out.spare_capacity_mut()[..x.len()]
        .par_chunks_mut(plane.max(1))
        .enumerate()
        .for_each(|(i, o)| f(i % channels, &x[i * plane..(i + 1) * plane], o));
    // SAFETY: the planes cover the buffer and the caller's `f` wrote each of them whole.
    unsafe { out.set_len(x.len()) };
    out
}

/// `f(channel, buf_plane, x_plane)` on every plane of `buf` in place, in parallel.
fn update_planes<T: Float>(
    buf: &mut [T],
    x: &[T],
    channels: usize,
    plane: usize,
    f: impl Fn(usize, &mut [T], &[T]) + Sync,
) {
    buf.par_chunks_mut(plane.max(1))
        .enumerate()
        .for_each(|(i, o)| f(i % channels, o, &x[i * plane..(i + 1) * plane]));
}

impl<T: Float> Tensor<T> {
    /// Batch normalisation of an NCHW tensor with optional per-channel `gamma` and `beta`.
    /// In `Train` mode also returns the batch statistics.
    pub fn batch_norm2d(
        &self,
        gamma: Option<&Tensor<T>>,
        beta: Option<&Tensor<T>>,
        mode: BatchNormMode<'_, T>,
    ) -> Result<(Tensor<T>, Option<BatchStats<T>>)> {
        const OP: &str = "batch_norm2d";
        let dims = nchw(OP, self)?;
        let [b, c, h, w] = dims;
        let count = b * h * w;
        for p in [gamma, beta].into_iter().flatten() {
            if p.shape() != [c] {
                return Err(Error::ShapeMismatch {
                    op: OP,
                    lhs: self.shape().to_vec(),
                    rhs: p.shape().to_vec(),
                });
            }
        }
        let (mean, var, eps, stats) = match mode {
            BatchNormMode::Train { eps } => {
                if count < 2 {
                    return Err(Error::InvalidShape {
                        op: OP,
                        expected: "more than one value per channel to train",
                        shape: self.shape().to_vec(),
                    });
                }
                let n = count as f64;
                let (mean, var): (Vec<f64>, Vec<f64>) =
                    channel_moments(self.data(), dims).into_iter().unzip();
                let stats = BatchStats {
                    mean: mean.iter().map(|&v| T::from_f64(v)).collect(),
                    var_biased: var.iter().map(|&v| T::from_f64(v)).collect(),
                    var_unbiased: var
                        .iter()
                        .map(|&v| T::from_f64(v * n / (n - 1.0)))
                        .collect(),
                };
                (mean, var, eps, Some(stats))
            }
            BatchNormMode::Eval {
                running_mean,
                running_var,
                eps,
            } => {
                if let Some(stat) = [running_mean, running_var].iter().find(|s| s.len() != c) {
                    return Err(Error::ShapeMismatch {
                        op: OP,
                        lhs: self.shape().to_vec(),
                        rhs: vec![stat.len()],
                    });
                }
                let f = |v: &[T]| v.iter().map(|x| x.to_f64()).collect::<Vec<f64>>();
                (f(running_mean), f(running_var), eps, None)
            }
        };
        let train = stats.is_some();
        let to_t = |v: &[f64]| v.iter().map(|&x| T::from_f64(x)).collect::<Vec<T>>();
        let invstd = to_t(
            &var.iter()
                .map(|v| 1.0 / (v + eps).sqrt())
                .collect::<Vec<f64>>(),
        );
        let mean = to_t(&mean);
        let gam: Vec<T> = gamma.map_or_else(|| vec![T::ONE; c], |g| g.data().to_vec());
        let bet: Vec<T> = beta.map_or_else(|| vec![T::ZERO; c], |g| g.data().to_vec());
        // SAFETY: the zip writes every element of the output plane (as long as the input's).
        let y = unsafe {
            map_planes(self.data(), c, h * w, |ch, x, o| {
                let (m, s, bb) = (mean[ch], invstd[ch] * gam[ch], bet[ch]);
                o.iter_mut().zip(x).for_each(|(o, x)| {
                    o.write((*x - m) * s + bb);
                });
            })
        };
        let y = Tensor::from_parts(y, self.shape().to_vec());
        let mut inputs = vec![self];
        inputs.extend(gamma);
        inputs.extend(beta);
        if !needs_grad(&inputs) {
            return Ok((y, stats));
        }
        let x = self.detach();
        let (has_gamma, has_beta) = (gamma.is_some(), beta.is_some());
        let y = record(OP, y, &inputs, move |mut dy, needs| {
            let moments = grad_moments(x.data(), &dy, &mean, &invstd, dims);
            let n = count as f64;
            // dx overwrites dy in place: nothing else needs dy once the moments are taken.
            let dx = needs[0].then(|| {
                update_planes(&mut dy, x.data(), c, h * w, |ch, g, x| {
                    let (m, is) = (mean[ch], invstd[ch]);
                    let k = gam[ch] * is;
                    if train {
                        let mean_dy = T::from_f64(moments[ch].0 / n);
                        let mean_dy_xhat = T::from_f64(moments[ch].1 / n);
                        for (g, x) in g.iter_mut().zip(x) {
                            let xhat = (*x - m) * is;
                            *g = k * (*g - mean_dy - xhat * mean_dy_xhat);
                        }
                    } else {
                        g.iter_mut().for_each(|g| *g = k * *g);
                    }
                });
                dy
            });
            let mut grads = vec![dx];
            let mut slot = 1;
            if has_gamma {
                grads.push(needs[slot].then(|| moments.iter().map(|m| T::from_f64(m.1)).collect()));
                slot += 1;
            }
            if has_beta {
                grads.push(needs[slot].then(|| moments.iter().map(|m| T::from_f64(m.0)).collect()));
            }
            grads
        })?;
        Ok((y, stats))
    }
}
