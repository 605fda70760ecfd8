//! Ops: one file per family, each with its forward kernel, its backward and its tests.
//! See README.md in this folder for the convention.

pub mod broadcast;
pub mod channel_mix;
pub mod conv;
pub mod conv_transpose;
pub mod dropout;
pub mod elementwise;
pub mod local_conv;
pub mod loss;
pub mod matmul;
pub mod norm;
pub mod pool;
pub mod random_walk;
pub mod reduce;
pub mod resize;
pub mod shape;
pub mod softmax;
pub mod softmax_exp;

use rayon::prelude::*;

/// Tensors with at least this many elements are processed in parallel.
pub(crate) const PARALLEL_MIN: usize = 1 << 15;
/// Elements per parallel work item: large enough to amortise scheduling, small enough to balance.
pub(crate) const CHUNK: usize = 1 << 14;

/// A buffer of `len` elements written once by `fill(offset, chunk)`, chunk by chunk (in
/// parallel for large buffers), without first zeroing it: for outputs that every kernel
/// overwrites whole, this saves a pass over memory.
///
/// # Safety
/// `fill` must write every element of the chunk it is given.
pub(crate) unsafe fn filled<U: Copy + Send + Sync>(
    len: usize,
    fill: impl Fn(usize, &mut [std::mem::MaybeUninit<U>]) + Sync,
) -> Vec<U> {
    let mut out = Vec::with_capacity(len);
    let spare = &mut out.spare_capacity_mut()[..len];
    if len >= PARALLEL_MIN {
        spare
            .par_chunks_mut(CHUNK)
            .enumerate()
            .for_each(|(i, c)| fill(i * CHUNK, c));
    } else {
        fill(0, spare);
    }
    // SAFETY: the chunks cover `[0, len)` and the caller's `fill` wrote each of their elements.
    unsafe { out.set_len(len) };
    out
}

/// A buffer of `len` elements in planes of `plane`: each plane is zeroed by the task that then
/// runs `f(index, plane)` on it, in parallel. Zeroing in the task, while the plane is about to
/// be used, is cheaper than a zero-filled allocation (one more pass over memory, on one thread).
pub(crate) fn zeroed_planes<U: crate::Float>(
    len: usize,
    plane: usize,
    f: impl Fn(usize, &mut [U]) + Sync,
) -> Vec<U> {
    let mut out = Vec::with_capacity(len);
    out.spare_capacity_mut()[..len]
        .par_chunks_mut(plane.max(1))
        .enumerate()
        .for_each(|(i, p)| {
            p.iter_mut().for_each(|e| {
                e.write(U::ZERO);
            });
            // SAFETY: every element of `p` was written just above.
            let p = unsafe { &mut *(p as *mut [std::mem::MaybeUninit<U>] as *mut [U]) };
            f(i, p);
        });
    // SAFETY: the planes cover `[0, len)` and each was zeroed.
    unsafe { out.set_len(len) };
    out
}

/// `f` applied to every element, in parallel for large inputs.
pub(crate) fn map<T: Copy + Send + Sync, U: Copy + Send + Sync>(
    x: &[T],
    f: impl Fn(T) -> U + Sync,
) -> Vec<U> {
    // SAFETY: the zip writes each element of the chunk (`x` is as long as the output).
    unsafe {
        filled(x.len(), |off, out| {
            let x = &x[off..off + out.len()];
            out.iter_mut().zip(x).for_each(|(o, &x)| {
                o.write(f(x));
            });
        })
    }
}

/// `y[i] = f(y[i], a[i], b[i])` in place, in parallel for large inputs (used by backward rules
/// that reuse the incoming gradient buffer).
pub(crate) fn update_with2<T: Copy + Send + Sync>(
    y: &mut [T],
    a: &[T],
    b: &[T],
    f: impl Fn(T, T, T) -> T + Sync,
) {
    if y.len() >= PARALLEL_MIN {
        y.par_chunks_mut(CHUNK)
            .zip(a.par_chunks(CHUNK))
            .zip(b.par_chunks(CHUNK))
            .for_each(|((y, a), b)| {
                for i in 0..y.len() {
                    y[i] = f(y[i], a[i], b[i]);
                }
            });
    } else {
        for i in 0..y.len() {
            y[i] = f(y[i], a[i], b[i]);
        }
    }
}
