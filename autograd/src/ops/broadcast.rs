//! Binary elementwise ops with full NumPy broadcasting, and the one place where a gradient is
//! summed back to the shape of a broadcast operand (`reduce_to_shape`).

use rayon::prelude::*;

use std::mem::MaybeUninit;

use crate::kernels::parallel::{filled, for_each_row, CHUNK, PARALLEL_MIN};
use crate::shape::{broadcast_shapes, broadcast_strides, coalesce, numel, strides};
use crate::tape::{needs_grad, record};
use crate::{Error, Float, Result, Tensor};

/// `out[i] = f(a[i'], b[i''])` over the broadcast of `a_shape` and `b_shape` (= `out_shape`).
pub fn binary_kernel<T: Float>(
    a: &[T],
    a_shape: &[usize],
    b: &[T],
    b_shape: &[usize],
    out_shape: &[usize],
    f: impl Fn(T, T) -> T + Sync,
) -> Vec<T> {
    let n = numel(out_shape);
    if a_shape == out_shape && b_shape == out_shape {
        // SAFETY: the zip writes each element of the chunk (a and b are as long as out).
        return unsafe {
            filled(n, |off, o| {
                let (a, b) = (&a[off..off + o.len()], &b[off..off + o.len()]);
                for ((o, &x), &y) in o.iter_mut().zip(a).zip(b) {
                    o.write(f(x, y));
                }
            })
        };
    }
    let sa = broadcast_strides(a_shape, out_shape);
    let sb = broadcast_strides(b_shape, out_shape);
    let (dims, st) = coalesce(out_shape, &[sa, sb, strides(out_shape)]);
    let inner = *dims.last().unwrap();
    let (ia, ib) = (st[0][dims.len() - 1], st[1][dims.len() - 1]);
    // Writes output row `r` (all of its `inner` elements).
    let row = |r: usize, o: &mut [MaybeUninit<T>]| {
        let (oa, ob) = row_offsets(r, &dims, &st[0], &st[1]);
        // Unit and zero inner strides get their own loops, which the compiler vectorises.
        match (ia, ib) {
            (1, 1) => {
                let (a, b) = (&a[oa..oa + inner], &b[ob..ob + inner]);
                for ((o, &x), &y) in o.iter_mut().zip(a).zip(b) {
                    o.write(f(x, y));
                }
            }
            (1, 0) => {
                let y = b[ob];
                for (o, &x) in o.iter_mut().zip(&a[oa..oa + inner]) {
                    o.write(f(x, y));
                }
            }
            (0, 1) => {
                let x = a[oa];
                for (o, &y) in o.iter_mut().zip(&b[ob..ob + inner]) {
                    o.write(f(x, y));
                }
            }
            _ => {
                for (j, o) in o.iter_mut().enumerate() {
                    o.write(f(a[oa + j * ia], b[ob + j * ib]));
                }
            }
        }
    };
    let mut out = Vec::with_capacity(n);
    for_each_row(&mut out.spare_capacity_mut()[..n], inner, n, row);
    // SAFETY: the rows of `inner` elements cover `[0, n)` and `row` writes each of them.
    unsafe { out.set_len(n) };
    out
}

/// Offsets into two operands of the start of row `r` (all axes but the last of `dims`).
fn row_offsets(mut r: usize, dims: &[usize], sa: &[usize], sb: &[usize]) -> (usize, usize) {
    let (mut oa, mut ob) = (0, 0);
    for d in (0..dims.len() - 1).rev() {
        let i = r % dims[d];
        r /= dims[d];
        oa += i * sa[d];
        ob += i * sb[d];
    }
    (oa, ob)
}

/// Sums `g` (of shape `g_shape`) over the axes along which `target` was broadcast to reach
/// `g_shape`, giving a buffer of `target`'s size. Every broadcasting op's backward uses this.
pub fn reduce_to_shape<T: Float>(g: Vec<T>, g_shape: &[usize], target: &[usize]) -> Vec<T> {
    if g_shape == target {
        return g;
    }
    sum_to_shape(&g, g_shape, target)
}

/// The summing part of `reduce_to_shape`, reading `g` in place (sum_axes uses it directly).
/// Sums are split into fixed partial sums, so results do not depend on thread timing.
pub fn sum_to_shape<T: Float>(g: &[T], g_shape: &[usize], target: &[usize]) -> Vec<T> {
    if g_shape == target {
        return g.to_vec();
    }
    let n_target = numel(target);
    if n_target == 1 {
        return vec![parallel_sum(g)];
    }
    let st = broadcast_strides(target, g_shape);
    let (dims, st) = coalesce(g_shape, &[st, strides(g_shape)]);
    let inner = *dims.last().unwrap();
    let it = st[0][dims.len() - 1];
    let rows = g.len() / inner;
    let accumulate = |acc: &mut [T], rows: std::ops::Range<usize>| {
        for r in rows {
            let (ot, og) = row_offsets(r, &dims, &st[0], &st[1]);
            let src = &g[og..og + inner];
            if it == 0 {
                acc[ot] += lane_sum(src);
            } else if it == 1 {
                let dst = &mut acc[ot..ot + inner];
                dst.iter_mut().zip(src).for_each(|(a, &v)| *a += v);
            } else {
                for (j, &v) in src.iter().enumerate() {
                    acc[ot + j * it] += v;
                }
            }
        }
    };
    if g.len() >= PARALLEL_MIN && n_target * 8 <= g.len() {
        let tasks = rayon::current_num_threads() * 4;
        let per = rows.div_ceil(tasks);
        let partials: Vec<Vec<T>> = (0..tasks)
            .into_par_iter()
            .map(|t| {
                let mut acc = vec![T::ZERO; n_target];
                accumulate(&mut acc, (t * per).min(rows)..((t + 1) * per).min(rows));
                acc
            })
            .collect();
        let mut total = vec![T::ZERO; n_target];
        for p in partials {
            total.iter_mut().zip(p).for_each(|(t, v)| *t += v);
        }
        total
    } else if g.len() >= PARALLEL_MIN && it == 0 && rows == n_target {
        // Row r sums whole into entry r (only the last axis is reduced): parallel over blocks
        // of output entries.
        let mut acc = vec![T::ZERO; n_target];
        let rows_per_task = (CHUNK / inner).max(1);
        acc.par_chunks_mut(rows_per_task)
            .enumerate()
            .for_each(|(t, out)| {
                for (k, o) in out.iter_mut().enumerate() {
                    let r = t * rows_per_task + k;
                    let (_, og) = row_offsets(r, &dims, &st[0], &st[1]);
                    *o = lane_sum(&g[og..og + inner]);
                }
            });
        acc
    } else {
        let mut acc = vec![T::ZERO; n_target];
        accumulate(&mut acc, 0..rows);
        acc
    }
}

/// The sum of a slice with 16 independent accumulators, so the compiler can vectorise it
/// (a single running sum is bound by the latency of one addition per element).
fn lane_sum<T: Float>(x: &[T]) -> T {
    const LANES: usize = 16;
    let mut acc = [T::ZERO; LANES];
    let mut chunks = x.chunks_exact(LANES);
    for c in &mut chunks {
        for i in 0..LANES {
            acc[i] += c[i];
        }
    }
    let tail: T = chunks.remainder().iter().copied().sum();
    acc.iter().copied().sum::<T>() + tail
}

/// The sum of every element: fixed chunks summed in parallel, then their partial sums.
fn parallel_sum<T: Float>(x: &[T]) -> T {
    if x.len() < PARALLEL_MIN {
        return lane_sum(x);
    }
    let partials: Vec<T> = x.par_chunks(CHUNK).map(lane_sum).collect();
    lane_sum(&partials)
}

/// `f(g, t)` over the output shape with `t` broadcast: the product rules of mul and div.
/// Generic (not a function pointer) so that `f` is inlined into the kernel.
fn grad_with<T: Float, F: Fn(T, T) -> T + Sync>(
    g: &[T],
    out_shape: &[usize],
    t: &Tensor<T>,
    f: F,
) -> Vec<T> {
    binary_kernel(g, out_shape, t.data(), t.shape(), out_shape, f)
}

#[derive(Clone, Copy)]
enum Binary {
    Add,
    Sub,
    Mul,
    Div,
}

impl<T: Float> Tensor<T> {
    fn binary(&self, other: &Tensor<T>, kind: Binary) -> Result<Tensor<T>> {
        let op = match kind {
            Binary::Add => "add",
            Binary::Sub => "sub",
            Binary::Mul => "mul",
            Binary::Div => "div",
        };
        let out_shape = broadcast_shapes(op, self.shape(), other.shape())?;
        // One kernel call per arm, so each closure is inlined (a `match` yielding closures
        // would coerce them to function pointers: one indirect call per element).
        let (a, sa, b, sb) = (self.data(), self.shape(), other.data(), other.shape());
        let y = match kind {
            Binary::Add => binary_kernel(a, sa, b, sb, &out_shape, |a, b| a + b),
            Binary::Sub => binary_kernel(a, sa, b, sb, &out_shape, |a, b| a - b),
            Binary::Mul => binary_kernel(a, sa, b, sb, &out_shape, |a, b| a * b),
            Binary::Div => binary_kernel(a, sa, b, sb, &out_shape, |a, b| a / b),
        };
        let y = Tensor::from_parts(y, out_shape.clone());
        if !needs_grad(&[self, other]) {
            return Ok(y);
        }
        let (a, b) = (self.detach(), other.detach());
        let y_saved = y.detach();
        record(op, y, &[self, other], move |g, needs| {
            let sa = a.shape();
            let sb = b.shape();
            let (ga, gb) = match kind {
                Binary::Add => (needs[0].then(|| g.clone()), needs[1].then(|| g.clone())),
                Binary::Sub => (
                    needs[0].then(|| g.clone()),
                    needs[1].then(|| g.iter().map(|v| -*v).collect()),
                ),
                Binary::Mul => (
                    needs[0].then(|| grad_with(&g, &out_shape, &b, |g, b| g * b)),
                    needs[1].then(|| grad_with(&g, &out_shape, &a, |g, a| g * a)),
                ),
                Binary::Div => {
                    let gb = needs[1].then(|| {
                        // d(a/b)/db = -y / b, with y = a / b already computed in forward.
                        let gy = grad_with(&g, &out_shape, &y_saved, |g, y| g * y);
                        binary_kernel(&gy, &out_shape, b.data(), sb, &out_shape, |gy, b| -gy / b)
                    });
                    (
                        needs[0].then(|| grad_with(&g, &out_shape, &b, |g, b| g / b)),
                        gb,
                    )
                }
            };
            vec![
                ga.map(|g| reduce_to_shape(g, &out_shape, sa)),
                gb.map(|g| reduce_to_shape(g, &out_shape, sb)),
            ]
        })
    }

    /// `self + other` with NumPy broadcasting.
    pub fn add(&self, other: &Tensor<T>) -> Result<Tensor<T>> {
        self.binary(other, Binary::Add)
    }

    /// `self - other` with NumPy broadcasting.
    pub fn sub(&self, other: &Tensor<T>) -> Result<Tensor<T>> {
        self.binary(other, Binary::Sub)
    }

    /// `self * other` elementwise with NumPy broadcasting.
    pub fn mul(&self, other: &Tensor<T>) -> Result<Tensor<T>> {
        self.binary(other, Binary::Mul)
    }

    /// `self / other` elementwise with NumPy broadcasting.
    pub fn div(&self, other: &Tensor<T>) -> Result<Tensor<T>> {
        self.binary(other, Binary::Div)
    }

    /// The values repeated along new leading axes and size-1 axes to reach `shape`.
    pub fn broadcast_to(&self, shape: &[usize]) -> Result<Tensor<T>> {
        let out = broadcast_shapes("broadcast_to", self.shape(), shape)?;
        if out != shape {
            return Err(Error::ShapeMismatch {
                op: "broadcast_to",
                lhs: self.shape().to_vec(),
                rhs: shape.to_vec(),
            });
        }
        let zero = [T::ZERO];
        let y = binary_kernel(self.data(), self.shape(), &zero, &[], shape, |a, _| a);
        let y = Tensor::from_parts(y, out.clone());
        let own = self.shape().to_vec();
        record("broadcast_to", y, &[self], move |g, _| {
            vec![Some(reduce_to_shape(g, &out, &own))]
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `sum_to_shape` by brute force: every element added into its broadcast target entry.
    fn naive(g: &[f64], g_shape: &[usize], target: &[usize]) -> Vec<f64> {
        let st = broadcast_strides(target, g_shape);
        let gs = strides(g_shape);
        let mut out = vec![0.0; numel(target)];
        for (flat, v) in g.iter().enumerate() {
            let at: usize = (0..g_shape.len())
                .map(|a| (flat / gs[a]) % g_shape[a] * st[a])
                .sum();
            out[at] += v;
        }
        out
    }

    #[test]
    fn every_reduction_path_matches_brute_force() {
        // Small and sequential, full reductions, many short rows, few long rows, and the
        // parallel partial sums (sizes above PARALLEL_MIN).
        let cases: [(&[usize], &[usize]); 7] = [
            (&[3, 4], &[1, 4]),
            (&[3, 4], &[3, 1]),
            (&[70001], &[1]),
            (&[20000, 5], &[20000, 1]),
            (&[2, 20000, 3], &[1, 20000, 1]),
            (&[64, 33, 40], &[33, 1]),
            (&[300, 400], &[1, 400]),
        ];
        for (shape, target) in cases {
            let g: Vec<f64> = (0..numel(shape))
                .map(|i| ((i * 37) % 101) as f64 - 50.0)
                .collect();
            let got = sum_to_shape(&g, shape, target);
            assert_eq!(got, naive(&g, shape, target), "{shape:?} -> {target:?}");
        }
    }
}
