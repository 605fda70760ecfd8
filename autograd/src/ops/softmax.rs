//! softmax and log_softmax along an axis, computed as `exp(x - max) / sum(exp(x - max))` so
//! that large inputs never overflow.
//!
//! The tensor is viewed as `(outer, n, inner)` with `n` the softmax axis; each of the `outer`
//! blocks is independent (and processed in parallel for large tensors). Inside a block the loops
//! run over the contiguous `inner` lanes, so the last axis (`inner = 1`) and inner axes (NCHW
//! channels, `inner = H*W`) both stream through memory.

use std::mem::MaybeUninit;

use crate::cpu::wide::wide;
use crate::kernels::max::{lane_max, max_nan};
use crate::kernels::parallel::{for_each_row, rows_filled};
use crate::kernels::softmax_exp::exp_shifted_sum_into;
use crate::shape::{normalize_axis, numel};
use crate::tape::{needs_grad, record};
use crate::{Float, Result, Tensor};

/// `softmax` (or `log_softmax` when `log`) over the middle axis of `x` viewed as
/// `(outer, n, inner)`.
pub fn softmax_kernel<T: Float>(
    x: &[T],
    (outer, n, inner): (usize, usize, usize),
    log: bool,
) -> Vec<T> {
    debug_assert_eq!(x.len(), outer * n * inner);
    rows_filled(x.len(), n * inner, |o, out| {
        let block = &x[o * n * inner..(o + 1) * n * inner];
        if inner == 1 {
            return wide!(softmax_row(block, out, log));
        }
        // The block is in cache as it is written, so starting from a copy is cheap.
        let out = out.write_copy_of_slice(block);
        wide!(softmax_lanes(block, out, inner, log));
        out
    })
}

/// One contiguous row into `y` (lane-parallel max and exp-sum, so both loops vectorise).
#[inline(always)]
fn softmax_row<'a, T: Float>(x: &[T], y: &'a mut [MaybeUninit<T>], log: bool) -> &'a mut [T] {
    if x.is_empty() {
        return y.write_copy_of_slice(x);
    }
    let max = lane_max(x);
    let (y, sum) = exp_shifted_sum_into(x, y, max);
    if log {
        let shift = max + sum.ln();
        y.iter_mut().zip(x).for_each(|(y, &x)| *y = x - shift);
    } else {
        let inv = T::ONE / sum;
        y.iter_mut().for_each(|y| *y *= inv);
    }
    y
}

/// `inner` independent softmaxes whose entries are `inner` apart.
#[inline(always)]
fn softmax_lanes<T: Float>(x: &[T], y: &mut [T], inner: usize, log: bool) {
    let mut max = x[..inner].to_vec();
    for row in x.chunks_exact(inner).skip(1) {
        max.iter_mut()
            .zip(row)
            .for_each(|(m, &v)| *m = max_nan(*m, v));
    }
    let mut sum = vec![T::ZERO; inner];
    for (yr, xr) in y.chunks_exact_mut(inner).zip(x.chunks_exact(inner)) {
        for i in 0..inner {
            yr[i] = (xr[i] - max[i]).exp();
            sum[i] += yr[i];
        }
    }
    if log {
        let shift: Vec<T> = max.iter().zip(&sum).map(|(&m, &s)| m + s.ln()).collect();
        for (yr, xr) in y.chunks_exact_mut(inner).zip(x.chunks_exact(inner)) {
            for i in 0..inner {
                yr[i] = xr[i] - shift[i];
            }
        }
    } else {
        let inv: Vec<T> = sum.iter().map(|&s| T::ONE / s).collect();
        for yr in y.chunks_exact_mut(inner) {
            yr.iter_mut().zip(&inv).for_each(|(y, &s)| *y *= s);
        }
    }
}

/// In place, the backward of softmax (`dx = y * (g - sum(g * y))`) or of log_softmax
/// (`dx = g - exp(y) * sum(g)`) over the middle axis, given the forward output `y`.
pub fn softmax_backward_kernel<T: Float>(
    g: &mut [T],
    y: &[T],
    (_, n, inner): (usize, usize, usize),
    log: bool,
) {
    let len = g.len();
    for_each_row(g, n * inner, len, |o, gb| {
        let yb = &y[o * n * inner..(o + 1) * n * inner];
        wide!(softmax_backward_block(gb, yb, inner, log));
    });
}

/// One `(n, inner)` block of `softmax_backward_kernel`.
#[inline(always)]
fn softmax_backward_block<T: Float>(gb: &mut [T], yb: &[T], inner: usize, log: bool) {
    let mut dot = vec![T::ZERO; inner];
    for (gr, yr) in gb.chunks_exact(inner).zip(yb.chunks_exact(inner)) {
        for i in 0..inner {
            dot[i] += if log { gr[i] } else { gr[i] * yr[i] };
        }
    }
    for (gr, yr) in gb.chunks_exact_mut(inner).zip(yb.chunks_exact(inner)) {
        for i in 0..inner {
            gr[i] = if log {
                gr[i] - yr[i].exp() * dot[i]
            } else {
                yr[i] * (gr[i] - dot[i])
            };
        }
    }
}

/// The `(outer, n, inner)` view of a tensor around `axis`.
pub(crate) fn axis_view(shape: &[usize], axis: usize) -> (usize, usize, usize) {
    (
        numel(&shape[..axis]),
        shape[axis],
        numel(&shape[axis + 1..]),
    )
}

impl<T: Float> Tensor<T> {
    fn softmax_impl(&self, op: &'static str, axis: isize, log: bool) -> Result<Tensor<T>> {
        let a = normalize_axis(op, axis, self.rank())?;
        let view = axis_view(self.shape(), a);
        let y = Tensor::from_parts(
            softmax_kernel(self.data(), view, log),
            self.shape().to_vec(),
        );
        if !needs_grad(&[self]) {
            return Ok(y);
        }
        let y_saved = y.data_arc().clone();
        record(op, y, &[self], move |mut g, _| {
            softmax_backward_kernel(&mut g, &y_saved, view, log);
            vec![Some(g)]
        })
    }

    /// `exp(x) / sum(exp(x))` along `axis`, as `torch.softmax(x, dim)`.
    pub fn softmax(&self, axis: isize) -> Result<Tensor<T>> {
        self.softmax_impl("softmax", axis, false)
    }

    /// `x - log(sum(exp(x)))` along `axis`, as `torch.log_softmax(x, dim)`: accurate even
    /// where the softmax itself underflows to 0.
    pub fn log_softmax(&self, axis: isize) -> Result<Tensor<T>> {
        self.softmax_impl("log_softmax", axis, true)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_the_textbook_formula_on_both_layouts() {
        let x = Tensor::<f64>::from_vec(vec![1.0, 2.0, 3.0, -1.0, 0.0, 4.0], &[2, 3]).unwrap();
        let s = x.softmax(1).unwrap();
        let e: Vec<f64> = [1.0f64, 2.0, 3.0].iter().map(|v| v.exp()).collect();
        let z: f64 = e.iter().sum();
        for (got, e) in s.data().iter().zip(&e) {
            assert!((got - e / z).abs() < 1e-15);
        }
        // Along axis 0 (inner = 3): columns are pairs.
        let s0 = x.softmax(0).unwrap();
        let want = 1.0 / (1.0 + (-1.0f64 - 1.0).exp());
        assert!((s0.data()[0] - want).abs() < 1e-15);
        let l = x.log_softmax(-1).unwrap();
        assert!((l.data()[2] - (3.0 - z.ln())).abs() < 1e-14);
    }

    #[test]
    fn nan_propagates_and_all_equal_rows_are_uniform() {
        let x = Tensor::<f32>::from_vec(vec![f32::NAN, 1.0, 5.0, 5.0], &[2, 2]).unwrap();
        let s = x.softmax(1).unwrap();
        assert!(s.data()[0].is_nan() && s.data()[1].is_nan());
        assert_eq!(&s.data()[2..], &[0.5, 0.5]);
    }
}
