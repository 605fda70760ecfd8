//! Reductions: sum and mean over everything or over chosen axes (with keepdim), max over an axis.

use crate::ops::broadcast::{binary_kernel, sum_to_shape};
use crate::shape::{normalize_axis, numel};
use crate::tape::record;
use crate::{Error, Float, Result, Tensor};

/// `g` (of shape `small`, a keepdim shape) repeated to `big`: the backward of a sum.
fn expand<T: Float>(g: &[T], small: &[usize], big: &[usize]) -> Vec<T> {
    binary_kernel(g, small, &[T::ZERO], &[], big, |g, _| g)
}

impl<T: Float> Tensor<T> {
    /// The sum of all elements, as a 0-d tensor.
    pub fn sum(&self) -> Result<Tensor<T>> {
        self.sum_axes(&[], false)
    }

    /// The mean of all elements, as a 0-d tensor.
    pub fn mean(&self) -> Result<Tensor<T>> {
        self.sum()?.mul_scalar(1.0 / self.numel().max(1) as f64)
    }

    /// Sum over `axes` (negative axes count from the end; empty means all axes). With `keepdim`
    /// the reduced axes stay as size 1, as in `torch.sum(x, dim, keepdim)`.
    pub fn sum_axes(&self, axes: &[isize], keepdim: bool) -> Result<Tensor<T>> {
        let rank = self.rank();
        let mut reduced = vec![axes.is_empty(); rank];
        for &a in axes {
            let a = normalize_axis("sum", a, rank)?;
            if reduced[a] {
                return Err(Error::invalid("sum", format!("axis {a} given twice")));
            }
            reduced[a] = true;
        }
        let keep: Vec<usize> = (0..rank)
            .map(|i| if reduced[i] { 1 } else { self.shape()[i] })
            .collect();
        let out_shape: Vec<usize> = if keepdim {
            keep.clone()
        } else {
            (0..rank)
                .filter(|&i| !reduced[i])
                .map(|i| self.shape()[i])
                .collect()
        };
        let y = sum_to_shape(self.data(), self.shape(), &keep);
        let y = Tensor::from_parts(y, out_shape);
        let big = self.shape().to_vec();
        record("sum", y, &[self], move |g, _| {
            vec![Some(expand(&g, &keep, &big))]
        })
    }

    /// Mean over `axes`, as `torch.mean(x, dim, keepdim)`.
    pub fn mean_axes(&self, axes: &[isize], keepdim: bool) -> Result<Tensor<T>> {
        let s = self.sum_axes(axes, keepdim)?;
        let count = self.numel() / s.numel().max(1);
        s.mul_scalar(1.0 / count.max(1) as f64)
    }

    /// Maximum along `axis`; the gradient goes to the first maximal element, as PyTorch's `max(dim)`.
    pub fn max_axis(&self, axis: isize, keepdim: bool) -> Result<Tensor<T>> {
        let rank = self.rank();
        let a = normalize_axis("max", axis, rank)?;
        let shape = self.shape();
        let n = shape[a];
        if n == 0 {
            return Err(Error::invalid(
                "max",
                "cannot take the max of an empty axis",
            ));
        }
        let outer = numel(&shape[..a]);
        let inner = numel(&shape[a + 1..]);
        let x = self.data();
        let mut values = vec![T::ZERO; outer * inner];
        let mut argmax = vec![0usize; outer * inner];
        for o in 0..outer {
            for i in 0..inner {
                let base = o * n * inner + i;
                let (mut best, mut at) = (x[base], 0);
                for k in 1..n {
                    let v = x[base + k * inner];
                    // NaN wins, as in PyTorch.
                    if v > best || (v.is_nan() && !best.is_nan()) {
                        best = v;
                        at = k;
                    }
                }
                values[o * inner + i] = best;
                argmax[o * inner + i] = at;
            }
        }
        let mut out_shape = shape.to_vec();
        if keepdim {
            out_shape[a] = 1;
        } else {
            out_shape.remove(a);
        }
        let y = Tensor::from_parts(values, out_shape);
        let len = self.numel();
        record("max", y, &[self], move |g, _| {
            let mut dx = vec![T::ZERO; len];
            for o in 0..outer {
                for i in 0..inner {
                    let j = o * inner + i;
                    dx[o * n * inner + argmax[j] * inner + i] = g[j];
                }
            }
            vec![Some(dx)]
        })
    }
}
