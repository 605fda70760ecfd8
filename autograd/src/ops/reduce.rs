//! Reductions: sum and mean over everything or over chosen axes (with keepdim), max over an axis.

use crate::kernels::max::{lane_max, max_nan};
use crate::kernels::parallel::rows_filled_by_work;
use crate::kernels::uninit::init_fill;
use crate::ops::broadcast::{binary_kernel, sum_to_shape};
use crate::shape::{normalize_axis, numel};
use crate::tape::{needs_grad, record};
use crate::{Error, Float, Result, Tensor};

/// The maximum over the middle axis of `x` viewed as `(outer, n, inner)`, with NaN winning
/// as in PyTorch; parallel over the outer blocks for large inputs.
pub fn max_kernel<T: Float>(x: &[T], (outer, n, inner): (usize, usize, usize)) -> Vec<T> {
    debug_assert_eq!(x.len(), outer * n * inner);
    rows_filled_by_work(outer * inner, inner, x.len(), |o, best| {
        let block = &x[o * n * inner..(o + 1) * n * inner];
        if inner == 1 {
            return init_fill(best, lane_max(block));
        }
        let best = best.write_copy_of_slice(&block[..inner]);
        for row in block.chunks_exact(inner).skip(1) {
            best.iter_mut()
                .zip(row)
                .for_each(|(b, &v)| *b = max_nan(*b, v));
        }
        best
    })
}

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
                return Err(Error::InvalidAxes {
                    op: "sum",
                    axes: axes.to_vec(),
                    rank,
                    expected: "each axis at most once",
                });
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
            return Err(Error::InvalidShape {
                op: "max",
                expected: "a non-empty axis",
                shape: shape.to_vec(),
            });
        }
        let view = (numel(&shape[..a]), n, numel(&shape[a + 1..]));
        let values = max_kernel(self.data(), view);
        let mut out_shape = shape.to_vec();
        if keepdim {
            out_shape[a] = 1;
        } else {
            out_shape.remove(a);
        }
        let y = Tensor::from_parts(values, out_shape);
        if !needs_grad(&[self]) {
            return Ok(y);
        }
        let (x, best) = (self.data_arc().clone(), y.data_arc().clone());
        let (outer, _, inner) = view;
        record("max", y, &[self], move |g, _| {
            // The gradient goes to the first element equal to the max (NaN matching NaN).
            let mut dx = vec![T::ZERO; x.len()];
            for o in 0..outer {
                for i in 0..inner {
                    let j = o * inner + i;
                    let hit = |k: usize| {
                        let v = x[(o * n + k) * inner + i];
                        v == best[j] || (v.is_nan() && best[j].is_nan())
                    };
                    let k = (0..n).find(|&k| hit(k)).unwrap_or(0);
                    dx[(o * n + k) * inner + i] = g[j];
                }
            }
            vec![Some(dx)]
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Tape;

    #[test]
    fn max_matches_brute_force_on_large_tensors_and_ties_take_the_first() {
        let x = Tensor::<f32>::uniform(&[300, 7, 50], -1.0, 1.0, 3);
        for axis in 0..3 {
            let got = x.max_axis(axis as isize, false).unwrap();
            let (o, n, i) = (
                numel(&x.shape()[..axis]),
                x.shape()[axis],
                numel(&x.shape()[axis + 1..]),
            );
            for (j, g) in got.data().iter().enumerate() {
                let want = (0..n)
                    .map(|k| x.data()[((j / i) * n + k) * i + j % i])
                    .fold(f32::NEG_INFINITY, f32::max);
                assert_eq!(*g, want, "axis {axis}, entry {j} of {}", o * i);
            }
        }
        let tape = Tape::new();
        let t = tape.leaf(
            &Tensor::from_vec(vec![1.0, 3.0, 3.0, f64::NAN, 0.0, f64::NAN], &[2, 3]).unwrap(),
        );
        let m = t.max_axis(1, false).unwrap();
        assert_eq!(m.data()[0], 3.0);
        assert!(m.data()[1].is_nan());
        let g = tape
            .backward(&m.narrow(0, 0, 1).unwrap().sum().unwrap())
            .unwrap();
        assert_eq!(g.get(&t).unwrap().data(), &[0.0, 1.0, 0.0, 0.0, 0.0, 0.0]);
    }

    #[test]
    fn bad_axes_are_typed_errors() {
        let x = Tensor::<f64>::zeros(&[2, 0, 3]);
        assert!(matches!(
            x.sum_axes(&[0, -3], false),
            Err(Error::InvalidAxes {
                op: "sum",
                rank: 3,
                ..
            })
        ));
        assert!(matches!(
            x.sum_axes(&[3], false),
            Err(Error::AxisOutOfRange {
                op: "sum",
                axis: 3,
                rank: 3
            })
        ));
        assert!(matches!(
            x.max_axis(1, false),
            Err(Error::InvalidShape { op: "max", .. })
        ));
    }
}
