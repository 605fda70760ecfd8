//! Content-dependent channel mixing of the guide filter layer (the paper's K''):
//! `Y[b,o,p] = sum_i M[b,o,i] X[b,i,p]` with one C' x C matrix per image (the reference code:
//! K'' after global pooling, a batched GEMM), or one matrix per pixel,
//! `Y[b,o,p] = sum_i M[b, o C + i, p] X[b,i,p]` with M of shape (B, C' C, H, W).
//! X is (B, C, *spatial); neither form builds any intermediate larger than its output.

use rayon::prelude::*;

use crate::kernels::parallel::zeroed_planes;
use crate::ops::matmul::batched_gemm;
use crate::shape::numel;
use crate::tape::{needs_grad, record};
use crate::{Error, Float, Result, Tensor};

/// Pixels processed together in the per-pixel kernels: the running sums stay in L1.
const TILE: usize = 1024;

/// Sizes of one `channel_mix` call.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ChannelMixShape {
    pub batch: usize,
    /// Input channels C.
    pub inputs: usize,
    /// Output channels C'.
    pub outputs: usize,
    /// Pixels per image (product of the spatial sizes).
    pub pixels: usize,
    /// One matrix per pixel (B, C' C, *spatial) instead of one per image (B, C', C).
    pub per_pixel: bool,
}

/// `out[i] += a[i] * b[i]`.
#[inline]
fn fma_into<T: Float>(out: &mut [T], a: &[T], b: &[T]) {
    for ((o, &a), &b) in out.iter_mut().zip(a).zip(b) {
        *o += a * b;
    }
}

/// Per-pixel forward: one work item per output plane (b, o), walking the pixels in tiles.
pub fn channel_mix_per_pixel_forward<T: Float>(x: &[T], m: &[T], s: &ChannelMixShape) -> Vec<T> {
    let (ci, co, p) = (s.inputs, s.outputs, s.pixels);
    zeroed_planes(s.batch * co * p, p, |plane, out| {
        let b = plane / co;
        let mp = &m[plane * ci * p..(plane + 1) * ci * p];
        let xb = &x[b * ci * p..(b + 1) * ci * p];
        for t0 in (0..p).step_by(TILE) {
            let t1 = (t0 + TILE).min(p);
            for i in 0..ci {
                fma_into(
                    &mut out[t0..t1],
                    &mp[i * p + t0..i * p + t1],
                    &xb[i * p + t0..i * p + t1],
                );
            }
        }
    })
}

/// Per-pixel gradient for X: `dX[b,i,p] = sum_o M[b, o C + i, p] dY[b,o,p]`.
pub fn channel_mix_per_pixel_backward_input<T: Float>(
    dy: &[T],
    m: &[T],
    s: &ChannelMixShape,
) -> Vec<T> {
    let (ci, co, p) = (s.inputs, s.outputs, s.pixels);
    zeroed_planes(s.batch * ci * p, p, |plane, out| {
        let (b, i) = (plane / ci, plane % ci);
        for t0 in (0..p).step_by(TILE) {
            let t1 = (t0 + TILE).min(p);
            for o in 0..co {
                let row = ((b * co + o) * ci + i) * p;
                let g = (b * co + o) * p;
                fma_into(
                    &mut out[t0..t1],
                    &m[row + t0..row + t1],
                    &dy[g + t0..g + t1],
                );
            }
        }
    })
}

/// Per-pixel gradient for M: `dM[b, o C + i, p] = dY[b,o,p] X[b,i,p]`.
pub fn channel_mix_per_pixel_backward_mix<T: Float>(
    dy: &[T],
    x: &[T],
    s: &ChannelMixShape,
) -> Vec<T> {
    let (ci, co, p) = (s.inputs, s.outputs, s.pixels);
    let len = s.batch * co * ci * p;
    let mut dm = Vec::with_capacity(len);
    dm.spare_capacity_mut()[..len]
        .par_chunks_mut(p.max(1))
        .enumerate()
        .for_each(|(row, out)| {
            let (b, o, i) = (row / (co * ci), (row / ci) % co, row % ci);
            let g = &dy[(b * co + o) * p..(b * co + o + 1) * p];
            let xi = &x[(b * ci + i) * p..(b * ci + i + 1) * p];
            for ((d, &g), &x) in out.iter_mut().zip(g).zip(xi) {
                d.write(g * x);
            }
        });
    // SAFETY: the rows of `p` cover `[0, len)` and the zip wrote each element (g and xi are
    // `p` long).
    unsafe { dm.set_len(len) };
    dm
}

/// Checks the operands of `channel_mix` and returns their sizes.
fn channel_mix_shape(x: &[usize], m: &[usize]) -> Result<ChannelMixShape> {
    let mismatch = || Error::ShapeMismatch {
        op: "channel_mix",
        lhs: x.to_vec(),
        rhs: m.to_vec(),
    };
    if x.len() < 3 || m.len() < 3 || m[0] != x[0] {
        return Err(mismatch());
    }
    let (batch, inputs, pixels) = (x[0], x[1], numel(&x[2..]));
    if m.len() == 3 && m[2] == inputs {
        return Ok(ChannelMixShape {
            batch,
            inputs,
            outputs: m[1],
            pixels,
            per_pixel: false,
        });
    }
    if m.len() == x.len()
        && m.len() > 3
        && m[2..] == x[2..]
        && inputs > 0
        && m[1].is_multiple_of(inputs)
    {
        return Ok(ChannelMixShape {
            batch,
            inputs,
            outputs: m[1] / inputs,
            pixels,
            per_pixel: true,
        });
    }
    Err(mismatch())
}

impl<T: Float> Tensor<T> {
    /// Channel mixing: `self` is X (B, C, *spatial); `mix` is one (C' x C) matrix per image,
    /// shape (B, C', C), or one per pixel, shape (B, C' C, *spatial) with entry [o, i] at
    /// channel `o C + i`. Returns (B, C', *spatial).
    /// A rank-3 `mix` is always per image; the per-pixel form needs at least two spatial axes
    /// (use (B, C, N, 1) for a flat X).
    pub fn channel_mix(&self, mix: &Tensor<T>) -> Result<Tensor<T>> {
        let s = channel_mix_shape(self.shape(), mix.shape())?;
        let mut out_shape = self.shape().to_vec();
        out_shape[1] = s.outputs;
        let (b, ci, co, p) = (s.batch, s.inputs, s.outputs, s.pixels);
        let y = if s.per_pixel {
            channel_mix_per_pixel_forward(self.data(), mix.data(), &s)
        } else {
            let mut y = vec![T::ZERO; b * co * p];
            let (m, x) = (mix.data(), self.data());
            batched_gemm(
                &mut y,
                m,
                false,
                co * ci,
                x,
                false,
                ci * p,
                (b, co, ci, p),
                false,
            );
            y
        };
        let y = Tensor::from_parts(y, out_shape);
        if !needs_grad(&[self, mix]) {
            return Ok(y);
        }
        let (x, m) = (self.detach(), mix.detach());
        record("channel_mix", y, &[self, mix], move |g, needs| {
            if s.per_pixel {
                let gx = needs[0].then(|| channel_mix_per_pixel_backward_input(&g, m.data(), &s));
                let gm = needs[1].then(|| channel_mix_per_pixel_backward_mix(&g, x.data(), &s));
                return vec![gx, gm];
            }
            // dX[b] = M[b]^T dY[b] (C x P), dM[b] = dY[b] X[b]^T (C' x C).
            let gx = needs[0].then(|| {
                let mut gx = vec![T::ZERO; b * ci * p];
                batched_gemm(
                    &mut gx,
                    m.data(),
                    true,
                    co * ci,
                    &g,
                    false,
                    co * p,
                    (b, ci, co, p),
                    false,
                );
                gx
            });
            let gm = needs[1].then(|| {
                let mut gm = vec![T::ZERO; b * co * ci];
                batched_gemm(
                    &mut gm,
                    &g,
                    false,
                    co * p,
                    x.data(),
                    true,
                    ci * p,
                    (b, co, p, ci),
                    false,
                );
                gm
            });
            vec![gx, gm]
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn per_image_and_per_pixel_agree_when_the_matrix_is_the_same_everywhere() {
        let (b, ci, co, h, w) = (2, 3, 4, 3, 5);
        let x = Tensor::<f64>::normal(&[b, ci, h, w], 0.0, 1.0, 1);
        let m = Tensor::<f64>::normal(&[b, co, ci], 0.0, 1.0, 2);
        let mut per_pixel = vec![0.0; b * co * ci * h * w];
        for (row, chunk) in per_pixel.chunks_mut(h * w).enumerate() {
            chunk.fill(m.data()[row]);
        }
        let mp = Tensor::from_vec(per_pixel, &[b, co * ci, h, w]).unwrap();
        let y1 = x.channel_mix(&m).unwrap();
        let y2 = x.channel_mix(&mp).unwrap();
        assert_eq!(y1.shape(), &[b, co, h, w]);
        assert!(y1.max_abs_diff(&y2) < 1e-12);
        // One entry by hand.
        let (bi, o, pix) = (1, 2, 7);
        let want: f64 = (0..ci)
            .map(|i| m.data()[(bi * co + o) * ci + i] * x.data()[(bi * ci + i) * h * w + pix])
            .sum();
        assert!((y1.data()[(bi * co + o) * h * w + pix] - want).abs() < 1e-12);
    }

    #[test]
    fn shapes_are_checked() {
        let x = Tensor::<f32>::zeros(&[2, 3, 4, 5]);
        assert_eq!(
            x.channel_mix(&Tensor::zeros(&[2, 6, 3])).unwrap().shape(),
            &[2, 6, 4, 5]
        );
        assert_eq!(
            x.channel_mix(&Tensor::zeros(&[2, 6, 4, 5]))
                .unwrap()
                .shape(),
            &[2, 2, 4, 5]
        );
        for bad in [
            &[2, 6, 4][..],
            &[1, 6, 3],
            &[2, 7, 4, 5],
            &[2, 6, 4, 4],
            &[2, 6],
        ] {
            assert!(
                matches!(
                    x.channel_mix(&Tensor::zeros(bad)),
                    Err(Error::ShapeMismatch { .. })
                ),
                "{bad:?}"
            );
        }
        let flat = Tensor::<f32>::zeros(&[1, 2, 10]);
        assert_eq!(
            flat.channel_mix(&Tensor::zeros(&[1, 4, 2]))
                .unwrap()
                .shape(),
            &[1, 4, 10]
        );
        assert!(flat.channel_mix(&Tensor::zeros(&[1, 8, 10])).is_err());
    }
}
