//! Ops that move values without arithmetic: reshape, squeeze/unsqueeze, permute/transpose,
//! concat, narrow, constant pad, flip and shift with zero fill.
//!
//! Three kernels do all the copying. `window_copy` places a source block at an offset inside a
//! destination of the same rank, filling the rest: it is narrow, pad and shift, and the
//! backward of narrow, pad, shift and concat. `permute_kernel` reorders axes; `flip_kernel`
//! reverses one. Each copies whole contiguous runs where it can and runs in parallel over
//! blocks of output rows for large tensors.

use crate::kernels::parallel::{for_each_row, rows_filled};
use crate::kernels::transpose::transpose_slabs;
use crate::kernels::uninit::{init_fill, init_window, init_with};
use crate::shape::{coalesce, normalize_axis, numel, strides};
use crate::tape::record;
use crate::{Error, Float, Result, Tensor};

/// A tensor of `dst_shape` whose element at index `i` is `src[i - offset]` (per axis) where that
/// lies inside `src_shape`, and `fill` elsewhere. Both shapes have the same rank.
pub fn window_copy<T: Copy + Send + Sync>(
    src: &[T],
    src_shape: &[usize],
    dst_shape: &[usize],
    offset: &[isize],
    fill: T,
) -> Vec<T> {
    debug_assert!(src_shape.len() == dst_shape.len() && offset.len() == dst_shape.len());
    let len = numel(dst_shape);
    if len == 0 || src.is_empty() {
        return vec![fill; len];
    }
    // Trailing axes copied whole fold into one contiguous run; `j` is the last axis that is not.
    let Some(j) = (0..dst_shape.len())
        .rev()
        .find(|&a| src_shape[a] != dst_shape[a] || offset[a] != 0)
    else {
        return src.to_vec();
    };
    let inner = numel(&dst_shape[j + 1..]);
    let (dst_row, src_row) = (dst_shape[j] * inner, src_shape[j] * inner);
    let shift = offset[j] * inner as isize;
    // Within a row, destination positions lo..hi come from the source row.
    let lo = shift.clamp(0, dst_row as isize) as usize;
    let hi = (src_row as isize + shift).clamp(0, dst_row as isize) as usize;
    let src_row_strides = strides(&src_shape[..j]);
    rows_filled(len, dst_row, |r, out| {
        let mut rem = r;
        let mut src_r = 0;
        for a in (0..j).rev() {
            let c = (rem % dst_shape[a]) as isize - offset[a];
            rem /= dst_shape[a];
            if c < 0 || c >= src_shape[a] as isize {
                return init_fill(out, fill);
            }
            src_r += c as usize * src_row_strides[a];
        }
        if lo >= hi {
            return init_fill(out, fill);
        }
        let start = ((src_r * src_row) as isize + lo as isize - shift) as usize;
        init_window(out, lo, &src[start..start + (hi - lo)], fill)
    })
}

/// The tensor of `shape` with its axes reordered: output axis `i` is input axis `perm[i]`.
pub fn permute_kernel<T: Float>(src: &[T], shape: &[usize], perm: &[usize]) -> Vec<T> {
    let out_shape: Vec<usize> = perm.iter().map(|&p| shape[p]).collect();
    let st = strides(shape);
    let src_st: Vec<usize> = perm.iter().map(|&p| st[p]).collect();
    let (dims, sts) = coalesce(&out_shape, &[src_st, strides(&out_shape)]);
    let last = dims.len() - 1;
    let (inner, step) = (dims[last], sts[0][last]);
    if step != 1 && last >= 1 && sts[0][last - 1] == 1 {
        // The source's contiguous axis is the output's second last: a batch of 2-D transposes,
        // done in tiles so that both sides stay in cache (a plain strided gather touches a new
        // cache line per element).
        let (rows, slab) = (dims[last - 1], dims[last - 1] * inner);
        let base = |s: usize| {
            let mut rem = s;
            let mut base = 0;
            for d in (0..last - 1).rev() {
                base += (rem % dims[d]) * sts[0][d];
                rem /= dims[d];
            }
            base
        };
        return transpose_slabs(src, src.len() / slab.max(1), (rows, inner), step, base);
    }
    rows_filled(src.len(), inner, |r, o| {
        let mut rem = r;
        let mut base = 0;
        for d in (0..last).rev() {
            base += (rem % dims[d]) * sts[0][d];
            rem /= dims[d];
        }
        if step == 1 {
            o.write_copy_of_slice(&src[base..base + inner])
        } else {
            let mut j = base;
            init_with(o, || {
                let v = src[j];
                j += step;
                v
            })
        }
    })
}

/// Reverses the middle axis of a tensor viewed as `(outer, n, inner)`.
pub fn flip_kernel<T: Float>(src: &[T], outer: usize, n: usize, inner: usize) -> Vec<T> {
    debug_assert_eq!(src.len(), outer * n * inner);
    // Output row `o * n + k` is source row `o * n + (n - 1 - k)`.
    rows_filled(src.len(), inner, |r, row| {
        let (o, k) = (r / n, r % n);
        let from = o * n + (n - 1 - k);
        row.write_copy_of_slice(&src[from * inner..(from + 1) * inner])
    })
}

/// Sizes before, along and after `axis`: the `(outer, n, inner)` view of a shape.
fn split_at_axis(shape: &[usize], axis: usize) -> (usize, usize, usize) {
    (
        numel(&shape[..axis]),
        shape[axis],
        numel(&shape[axis + 1..]),
    )
}

/// An offset vector that is zero except `value` on `axis`.
fn offset_on(rank: usize, axis: usize, value: isize) -> Vec<isize> {
    let mut o = vec![0; rank];
    o[axis] = value;
    o
}

impl<T: Float> Tensor<T> {
    /// The same elements in row-major order under a new shape (no copy), as `torch.reshape`.
    pub fn reshape(&self, shape: &[usize]) -> Result<Tensor<T>> {
        if numel(shape) != self.numel() {
            return Err(Error::ElementCount {
                op: "reshape",
                len: self.numel(),
                shape: shape.to_vec(),
            });
        }
        let y = self.share_with_shape(shape.to_vec());
        record("reshape", y, &[self], |g, _| vec![Some(g)])
    }

    /// Removes `axis` if its size is 1; otherwise returns the tensor unchanged (as PyTorch).
    pub fn squeeze(&self, axis: isize) -> Result<Tensor<T>> {
        let a = normalize_axis("squeeze", axis, self.rank())?;
        let mut shape = self.shape().to_vec();
        if shape[a] == 1 {
            shape.remove(a);
        }
        self.reshape(&shape)
    }

    /// Inserts a size-1 axis so that it becomes axis `axis` of the result (`-1` appends).
    pub fn unsqueeze(&self, axis: isize) -> Result<Tensor<T>> {
        let a = normalize_axis("unsqueeze", axis, self.rank() + 1)?;
        let mut shape = self.shape().to_vec();
        shape.insert(a, 1);
        self.reshape(&shape)
    }

    /// Reorders the axes: axis `i` of the result is axis `axes[i]` of `self`, as `torch.permute`.
    pub fn permute(&self, axes: &[isize]) -> Result<Tensor<T>> {
        let rank = self.rank();
        let not_a_permutation = || Error::InvalidAxes {
            op: "permute",
            axes: axes.to_vec(),
            rank,
            expected: "every axis once",
        };
        if axes.len() != rank {
            return Err(not_a_permutation());
        }
        let mut perm = Vec::with_capacity(rank);
        let mut seen = vec![false; rank];
        for &a in axes {
            let a = normalize_axis("permute", a, rank)?;
            if std::mem::replace(&mut seen[a], true) {
                return Err(not_a_permutation());
            }
            perm.push(a);
        }
        let shape = self.shape().to_vec();
        let out_shape: Vec<usize> = perm.iter().map(|&p| shape[p]).collect();
        let y = Tensor::from_parts(
            permute_kernel(self.data(), &shape, &perm),
            out_shape.clone(),
        );
        let mut inverse = vec![0; rank];
        for (i, &p) in perm.iter().enumerate() {
            inverse[p] = i;
        }
        record("permute", y, &[self], move |g, _| {
            vec![Some(permute_kernel(&g, &out_shape, &inverse))]
        })
    }

    /// Swaps two axes, as `torch.transpose(a, b)`.
    pub fn transpose(&self, a: isize, b: isize) -> Result<Tensor<T>> {
        let rank = self.rank();
        let (a, b) = (
            normalize_axis("transpose", a, rank)?,
            normalize_axis("transpose", b, rank)?,
        );
        let mut axes: Vec<isize> = (0..rank as isize).collect();
        axes.swap(a, b);
        self.permute(&axes)
    }

    /// Joins tensors along `axis`; every other axis must agree, as `torch.cat`.
    pub fn concat(tensors: &[&Tensor<T>], axis: isize) -> Result<Tensor<T>> {
        let first = tensors
            .first()
            .ok_or_else(|| Error::invalid("concat", "no tensors to join"))?;
        let rank = first.rank();
        let a = normalize_axis("concat", axis, rank)?;
        for t in &tensors[1..] {
            let fits =
                t.rank() == rank && (0..rank).all(|i| i == a || t.shape()[i] == first.shape()[i]);
            if !fits {
                return Err(Error::ShapeMismatch {
                    op: "concat",
                    lhs: first.shape().to_vec(),
                    rhs: t.shape().to_vec(),
                });
            }
        }
        let sizes: Vec<usize> = tensors.iter().map(|t| t.shape()[a]).collect();
        let total: usize = sizes.iter().sum();
        let mut out_shape = first.shape().to_vec();
        out_shape[a] = total;
        let (_, _, inner) = split_at_axis(&out_shape, a);
        let mut out = vec![T::ZERO; numel(&out_shape)];
        let len = out.len();
        for_each_row(&mut out, total * inner, len, |o, row| {
            let mut at = 0;
            for (t, &n) in tensors.iter().zip(&sizes) {
                let run = n * inner;
                row[at..at + run].copy_from_slice(&t.data()[o * run..(o + 1) * run]);
                at += run;
            }
        });
        let y = Tensor::from_parts(out, out_shape.clone());
        let shapes: Vec<Vec<usize>> = tensors.iter().map(|t| t.shape().to_vec()).collect();
        record("concat", y, tensors, move |g, needs| {
            let mut start = 0isize;
            shapes
                .iter()
                .zip(needs)
                .map(|(shape, &need)| {
                    let offset = offset_on(rank, a, -start);
                    start += shape[a] as isize;
                    need.then(|| window_copy(&g, &out_shape, shape, &offset, T::ZERO))
                })
                .collect()
        })
    }

    /// The `len` entries starting at `start` along `axis`, as `torch.narrow`.
    pub fn narrow(&self, axis: isize, start: usize, len: usize) -> Result<Tensor<T>> {
        let rank = self.rank();
        let a = normalize_axis("narrow", axis, rank)?;
        let n = self.shape()[a];
        if start.checked_add(len).is_none_or(|end| end > n) {
            return Err(Error::RangeOutOfAxis {
                op: "narrow",
                axis: a,
                start,
                end: start.saturating_add(len),
                shape: self.shape().to_vec(),
            });
        }
        let shape = self.shape().to_vec();
        let mut out_shape = shape.clone();
        out_shape[a] = len;
        let offset = offset_on(rank, a, -(start as isize));
        let y = window_copy(self.data(), &shape, &out_shape, &offset, T::ZERO);
        let y = Tensor::from_parts(y, out_shape.clone());
        record("narrow", y, &[self], move |g, _| {
            let back = offset_on(rank, a, start as isize);
            vec![Some(window_copy(&g, &out_shape, &shape, &back, T::ZERO))]
        })
    }

    /// Pads every axis with `value`: `pads[i] = (before, after)` for axis `i` (one pair per axis,
    /// first axis first; note that `torch.nn.functional.pad` lists the last axis first).
    pub fn pad_constant(&self, pads: &[(usize, usize)], value: f64) -> Result<Tensor<T>> {
        let rank = self.rank();
        if pads.len() != rank {
            return Err(Error::RankMismatch {
                op: "pad_constant",
                expected: pads.len(),
                shape: self.shape().to_vec(),
            });
        }
        let shape = self.shape().to_vec();
        let out_shape: Vec<usize> = shape
            .iter()
            .zip(pads)
            .map(|(d, (b, a))| d + b + a)
            .collect();
        let offset: Vec<isize> = pads.iter().map(|(b, _)| *b as isize).collect();
        let y = window_copy(self.data(), &shape, &out_shape, &offset, T::from_f64(value));
        let y = Tensor::from_parts(y, out_shape.clone());
        record("pad_constant", y, &[self], move |g, _| {
            let back: Vec<isize> = offset.iter().map(|o| -o).collect();
            vec![Some(window_copy(&g, &out_shape, &shape, &back, T::ZERO))]
        })
    }

    /// Reverses the order of the entries along `axis`, as `torch.flip`.
    pub fn flip(&self, axis: isize) -> Result<Tensor<T>> {
        let a = normalize_axis("flip", axis, self.rank())?;
        let (outer, n, inner) = split_at_axis(self.shape(), a);
        let y = Tensor::from_parts(
            flip_kernel(self.data(), outer, n, inner),
            self.shape().to_vec(),
        );
        record("flip", y, &[self], move |g, _| {
            vec![Some(flip_kernel(&g, outer, n, inner))]
        })
    }

    /// Moves the entries `offset` places along `axis` (towards higher indices when positive),
    /// filling the vacated places with zeros: `y[.., i, ..] = x[.., i - offset, ..]`. Like
    /// `torch.roll` without the wrap-around.
    pub fn shift(&self, axis: isize, offset: isize) -> Result<Tensor<T>> {
        let rank = self.rank();
        let a = normalize_axis("shift", axis, rank)?;
        let shape = self.shape().to_vec();
        let y = window_copy(
            self.data(),
            &shape,
            &shape,
            &offset_on(rank, a, offset),
            T::ZERO,
        );
        let y = Tensor::from_parts(y, shape.clone());
        record("shift", y, &[self], move |g, _| {
            let back = offset_on(rank, a, -offset);
            vec![Some(window_copy(&g, &shape, &shape, &back, T::ZERO))]
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn t(v: &[f64], s: &[usize]) -> Tensor<f64> {
        Tensor::from_vec(v.to_vec(), s).unwrap()
    }

    #[test]
    fn values_land_where_pytorch_puts_them() {
        let x = t(&[1.0, 2.0, 3.0, 4.0, 5.0, 6.0], &[2, 3]);
        assert_eq!(
            x.transpose(0, 1).unwrap().data(),
            &[1.0, 4.0, 2.0, 5.0, 3.0, 6.0]
        );
        assert_eq!(x.narrow(1, 1, 2).unwrap().data(), &[2.0, 3.0, 5.0, 6.0]);
        assert_eq!(x.flip(1).unwrap().data(), &[3.0, 2.0, 1.0, 6.0, 5.0, 4.0]);
        assert_eq!(x.flip(0).unwrap().data(), &[4.0, 5.0, 6.0, 1.0, 2.0, 3.0]);
        assert_eq!(
            x.shift(1, 1).unwrap().data(),
            &[0.0, 1.0, 2.0, 0.0, 4.0, 5.0]
        );
        assert_eq!(
            x.shift(0, -1).unwrap().data(),
            &[4.0, 5.0, 6.0, 0.0, 0.0, 0.0]
        );
        assert_eq!(x.shift(1, 7).unwrap().data(), &[0.0; 6]);
        let p = x.pad_constant(&[(1, 0), (0, 1)], -1.0).unwrap();
        assert_eq!(p.shape(), &[3, 4]);
        assert_eq!(
            p.data(),
            &[-1.0, -1.0, -1.0, -1.0, 1.0, 2.0, 3.0, -1.0, 4.0, 5.0, 6.0, -1.0]
        );
        let c = Tensor::concat(&[&x, &t(&[7.0, 8.0], &[2, 1])], 1).unwrap();
        assert_eq!(c.data(), &[1.0, 2.0, 3.0, 7.0, 4.0, 5.0, 6.0, 8.0]);
        assert_eq!(x.unsqueeze(-1).unwrap().shape(), &[2, 3, 1]);
        assert_eq!(x.unsqueeze(0).unwrap().squeeze(0).unwrap().shape(), &[2, 3]);
        assert_eq!(x.squeeze(0).unwrap().shape(), &[2, 3]);
    }

    #[test]
    fn bad_arguments_are_errors_naming_the_op() {
        let x = Tensor::<f64>::zeros(&[2, 3]);
        assert!(matches!(
            x.reshape(&[4]),
            Err(Error::ElementCount { op: "reshape", .. })
        ));
        for axes in [&[0, 0][..], &[0]] {
            assert!(matches!(
                x.permute(axes),
                Err(Error::InvalidAxes {
                    op: "permute",
                    rank: 2,
                    ..
                })
            ));
        }
        assert!(matches!(
            x.narrow(1, 2, 2),
            Err(Error::RangeOutOfAxis {
                op: "narrow",
                axis: 1,
                start: 2,
                end: 4,
                ..
            })
        ));
        assert!(matches!(
            x.narrow(1, usize::MAX, 2),
            Err(Error::RangeOutOfAxis {
                end: usize::MAX,
                ..
            })
        ));
        assert!(matches!(
            x.pad_constant(&[(1, 1)], 0.0),
            Err(Error::RankMismatch {
                op: "pad_constant",
                expected: 1,
                ..
            })
        ));
        assert!(matches!(
            x.flip(2),
            Err(Error::AxisOutOfRange {
                op: "flip",
                axis: 2,
                rank: 2
            })
        ));
        assert!(Tensor::<f64>::concat(&[], 0).is_err());
        let y = Tensor::<f64>::zeros(&[3, 3]);
        assert!(matches!(
            Tensor::concat(&[&x, &y], 1),
            Err(Error::ShapeMismatch { op: "concat", .. })
        ));
    }
}
