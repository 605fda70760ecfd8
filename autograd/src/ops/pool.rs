//! Pooling over NCHW planes: max (argmax backward), average (padding counted in the divisor,
//! PyTorch's default `count_include_pad=True`) and global average to `(B, C, 1, 1)`.
//! Output sizes follow PyTorch with `ceil_mode=False`.

use rayon::prelude::*;

use crate::ops::conv::{conv_out_len, nchw};
use crate::tape::{needs_grad, record};
use crate::{Error, Float, Result, Tensor};

/// One pooling window configuration on `(H, W)` planes.
#[derive(Clone, Copy, Debug)]
struct Window {
    in_hw: (usize, usize),
    out_hw: (usize, usize),
    kernel: (usize, usize),
    stride: (usize, usize),
    padding: (usize, usize),
}

impl Window {
    fn new(
        op: &'static str,
        in_hw: (usize, usize),
        kernel: (usize, usize),
        stride: (usize, usize),
        padding: (usize, usize),
    ) -> Result<Self> {
        let bad = |why: &str| {
            Error::invalid(
                op,
                format!("kernel {kernel:?}, stride {stride:?}, padding {padding:?} on input {in_hw:?}: {why}"),
            )
        };
        if kernel.0 == 0 || kernel.1 == 0 || stride.0 == 0 || stride.1 == 0 {
            return Err(bad("kernel and stride must be positive"));
        }
        if 2 * padding.0 > kernel.0 || 2 * padding.1 > kernel.1 {
            return Err(bad("padding must be at most half the kernel"));
        }
        let ho = conv_out_len(in_hw.0, kernel.0, stride.0, padding.0, 1);
        let wo = conv_out_len(in_hw.1, kernel.1, stride.1, padding.1, 1);
        match (ho, wo) {
            (Some(h), Some(w)) => Ok(Window {
                in_hw,
                out_hw: (h, w),
                kernel,
                stride,
                padding,
            }),
            _ => Err(bad("the kernel is larger than the padded input")),
        }
    }

    /// The input rows (or columns) `[lo, hi)` covered by output index `o` along one axis.
    fn span(o: usize, k: usize, s: usize, p: usize, len: usize) -> (usize, usize) {
        let start = (o * s) as isize - p as isize;
        let lo = start.max(0) as usize;
        let hi = ((start + k as isize).max(0) as usize).min(len);
        (lo.min(hi), hi)
    }

    fn rows(&self, oh: usize) -> (usize, usize) {
        Self::span(
            oh,
            self.kernel.0,
            self.stride.0,
            self.padding.0,
            self.in_hw.0,
        )
    }

    fn cols(&self, ow: usize) -> (usize, usize) {
        Self::span(
            ow,
            self.kernel.1,
            self.stride.1,
            self.padding.1,
            self.in_hw.1,
        )
    }

    fn in_plane(&self) -> usize {
        self.in_hw.0 * self.in_hw.1
    }

    fn out_plane(&self) -> usize {
        self.out_hw.0 * self.out_hw.1
    }
}

/// Max pooling of every plane; also returns, per output, the index of its maximum in its plane.
fn max_pool_kernel<T: Float>(x: &[T], win: &Window) -> (Vec<T>, Vec<u32>) {
    let planes = x.len() / win.in_plane().max(1);
    let mut y = vec![T::ZERO; planes * win.out_plane()];
    let mut arg = vec![0u32; y.len()];
    let wi = win.in_hw.1;
    y.par_chunks_mut(win.out_plane())
        .zip(arg.par_chunks_mut(win.out_plane()))
        .zip(x.par_chunks(win.in_plane()))
        .for_each(|((y, arg), x)| {
            for oh in 0..win.out_hw.0 {
                let (r0, r1) = win.rows(oh);
                for ow in 0..win.out_hw.1 {
                    let (c0, c1) = win.cols(ow);
                    let mut best = r0 * wi + c0;
                    for r in r0..r1 {
                        for i in r * wi + c0..r * wi + c1 {
                            // NaN wins, as in PyTorch, so it propagates.
                            if x[i] > x[best] || x[i].is_nan() {
                                best = i;
                            }
                        }
                    }
                    y[oh * win.out_hw.1 + ow] = x[best];
                    arg[oh * win.out_hw.1 + ow] = best as u32;
                }
            }
        });
    (y, arg)
}

/// Average pooling of every plane, dividing by the full kernel area.
fn avg_pool_kernel<T: Float>(x: &[T], win: &Window) -> Vec<T> {
    let planes = x.len() / win.in_plane().max(1);
    let mut y = vec![T::ZERO; planes * win.out_plane()];
    let wi = win.in_hw.1;
    let inv = T::ONE / T::from_usize(win.kernel.0 * win.kernel.1);
    y.par_chunks_mut(win.out_plane())
        .zip(x.par_chunks(win.in_plane()))
        .for_each(|(y, x)| {
            for oh in 0..win.out_hw.0 {
                let (r0, r1) = win.rows(oh);
                for ow in 0..win.out_hw.1 {
                    let (c0, c1) = win.cols(ow);
                    let s: T = (r0..r1)
                        .map(|r| x[r * wi + c0..r * wi + c1].iter().copied().sum::<T>())
                        .sum();
                    y[oh * win.out_hw.1 + ow] = s * inv;
                }
            }
        });
    y
}

/// The adjoint of `avg_pool_kernel`: every output's gradient spread over its window.
fn avg_pool_backward<T: Float>(dy: &[T], win: &Window) -> Vec<T> {
    let planes = dy.len() / win.out_plane().max(1);
    let mut dx = vec![T::ZERO; planes * win.in_plane()];
    let wi = win.in_hw.1;
    let inv = T::ONE / T::from_usize(win.kernel.0 * win.kernel.1);
    dx.par_chunks_mut(win.in_plane())
        .zip(dy.par_chunks(win.out_plane()))
        .for_each(|(dx, dy)| {
            for oh in 0..win.out_hw.0 {
                let (r0, r1) = win.rows(oh);
                for ow in 0..win.out_hw.1 {
                    let (c0, c1) = win.cols(ow);
                    let g = dy[oh * win.out_hw.1 + ow] * inv;
                    for r in r0..r1 {
                        dx[r * wi + c0..r * wi + c1]
                            .iter_mut()
                            .for_each(|d| *d += g);
                    }
                }
            }
        });
    dx
}

impl<T: Float> Tensor<T> {
    fn pool_window(
        &self,
        op: &'static str,
        kernel: (usize, usize),
        stride: (usize, usize),
        padding: (usize, usize),
    ) -> Result<([usize; 4], Window)> {
        let dims = nchw(op, self)?;
        Ok((
            dims,
            Window::new(op, (dims[2], dims[3]), kernel, stride, padding)?,
        ))
    }

    /// Max pooling, as `torch.nn.functional.max_pool2d` (padding reads as minus infinity).
    pub fn max_pool2d(
        &self,
        kernel: (usize, usize),
        stride: (usize, usize),
        padding: (usize, usize),
    ) -> Result<Tensor<T>> {
        let ([b, c, _, _], win) = self.pool_window("max_pool2d", kernel, stride, padding)?;
        let (y, arg) = max_pool_kernel(self.data(), &win);
        let y = Tensor::from_parts(y, vec![b, c, win.out_hw.0, win.out_hw.1]);
        if !needs_grad(&[self]) {
            return Ok(y);
        }
        record("max_pool2d", y, &[self], move |dy, _| {
            let mut dx = vec![T::ZERO; b * c * win.in_plane()];
            dx.par_chunks_mut(win.in_plane())
                .zip(
                    dy.par_chunks(win.out_plane())
                        .zip(arg.par_chunks(win.out_plane())),
                )
                .for_each(|(dx, (dy, arg))| {
                    for (g, &i) in dy.iter().zip(arg) {
                        dx[i as usize] += *g;
                    }
                });
            vec![Some(dx)]
        })
    }

    /// Average pooling, as `torch.nn.functional.avg_pool2d` with its defaults.
    pub fn avg_pool2d(
        &self,
        kernel: (usize, usize),
        stride: (usize, usize),
        padding: (usize, usize),
    ) -> Result<Tensor<T>> {
        let ([b, c, _, _], win) = self.pool_window("avg_pool2d", kernel, stride, padding)?;
        let y = avg_pool_kernel(self.data(), &win);
        let y = Tensor::from_parts(y, vec![b, c, win.out_hw.0, win.out_hw.1]);
        record("avg_pool2d", y, &[self], move |dy, _| {
            vec![Some(avg_pool_backward(&dy, &win))]
        })
    }

    /// The mean of every plane, shaped `(B, C, 1, 1)`.
    pub fn global_avg_pool2d(&self) -> Result<Tensor<T>> {
        let [b, c, h, w] = nchw("global_avg_pool2d", self)?;
        if h * w == 0 {
            return Err(Error::InvalidShape {
                op: "global_avg_pool2d",
                expected: "non-empty planes",
                shape: self.shape().to_vec(),
            });
        }
        let inv = T::ONE / T::from_usize(h * w);
        let y: Vec<T> = self
            .data()
            .par_chunks(h * w)
            .map(|p| p.iter().copied().sum::<T>() * inv)
            .collect();
        let y = Tensor::from_parts(y, vec![b, c, 1, 1]);
        record("global_avg_pool2d", y, &[self], move |dy, _| {
            let mut dx = vec![T::ZERO; b * c * h * w];
            dx.par_chunks_mut(h * w)
                .zip(&dy)
                .for_each(|(d, g)| d.fill(*g * inv));
            vec![Some(dx)]
        })
    }
}
