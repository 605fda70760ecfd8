//! The parallel loops every op builds its outputs with: buffers filled chunk by chunk or row
//! by row (without zeroing them first), and elementwise maps, in parallel on the rayon pool
//! once the work is large enough to pay for the scheduling.

use std::mem::MaybeUninit;

use rayon::prelude::*;

use crate::kernels::uninit::init_fill;

/// Tensors with at least this many elements are processed in parallel.
pub(crate) const PARALLEL_MIN: usize = 1 << 15;
/// Elements per parallel work item: large enough to amortise scheduling, small enough to balance.
pub(crate) const CHUNK: usize = 1 << 14;
/// GEMMs with at least this many multiply-adds use faer's parallel kernel; smaller ones run
/// sequentially (and callers parallelise across a batch instead, where they have one).
pub(crate) const PARALLEL_GEMM_MIN: usize = 1 << 18;

/// faer's parallelism for a GEMM of `multiply_adds` (m * k * n) multiply-adds.
pub(crate) fn gemm_par(multiply_adds: usize) -> faer::Par {
    if multiply_adds >= PARALLEL_GEMM_MIN {
        faer::Par::rayon(0)
    } else {
        faer::Par::Seq
    }
}

/// A buffer of `len` elements written once by `fill(offset, chunk)`, chunk by chunk (in
/// parallel for large buffers), without first zeroing it: for outputs that every kernel
/// overwrites whole, this saves a pass over memory.
///
/// # Safety
/// `fill` must write every element of the chunk it is given.
pub(crate) unsafe fn filled<U: Copy + Send + Sync>(
    len: usize,
    fill: impl Fn(usize, &mut [MaybeUninit<U>]) + Sync,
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
/// runs `f(index, plane)` on it, in parallel over blocks of planes for large buffers. Zeroing
/// in the task, while the plane is about to be used, is cheaper than a zero-filled allocation
/// (one more pass over memory, on one thread); blocks of planes, not single planes, keep the
/// scheduling cost small when planes are small (920 elements at 23x40).
pub(crate) fn zeroed_planes<U: crate::Float>(
    len: usize,
    plane: usize,
    f: impl Fn(usize, &mut [U]) + Sync,
) -> Vec<U> {
    rows_filled(len, plane, |i, p| {
        let p = init_fill(p, U::ZERO);
        f(i, p);
        p
    })
}

/// A buffer of `len` elements built row by row (rows of `row_len`, in parallel over blocks of
/// rows for large buffers) without zeroing it first. `row(r, uninit)` initialises row `r` and
/// returns it; it must hand back the very slice it was given (checked), which safe code can
/// only do by writing every element (`write_copy_of_slice`, the helpers of `uninit`).
pub(crate) fn rows_filled<T: Copy + Send + Sync>(
    len: usize,
    row_len: usize,
    row: impl for<'a> Fn(usize, &'a mut [MaybeUninit<T>]) -> &'a mut [T] + Sync,
) -> Vec<T> {
    rows_filled_by_work(len, row_len, len, row)
}

/// `rows_filled` where building the rows reads `work` elements in all, more than it writes (a
/// reduction writes one value per row): parallelism and task sizes follow the work.
pub(crate) fn rows_filled_by_work<T: Copy + Send + Sync>(
    len: usize,
    row_len: usize,
    work: usize,
    row: impl for<'a> Fn(usize, &'a mut [MaybeUninit<T>]) -> &'a mut [T] + Sync,
) -> Vec<T> {
    let mut out = Vec::with_capacity(len);
    if len == 0 || row_len == 0 {
        return out;
    }
    assert!(
        len.is_multiple_of(row_len),
        "rows_filled: a bug in the caller"
    );
    let one = |r: usize, uninit: &mut [MaybeUninit<T>]| {
        let (ptr, n) = (uninit.as_ptr() as *const T, uninit.len());
        let init = row(r, uninit);
        assert!(
            std::ptr::eq(init.as_ptr(), ptr) && init.len() == n,
            "rows_filled: the row closure returned another slice"
        );
    };
    for_each_row(&mut out.spare_capacity_mut()[..len], row_len, work, one);
    // SAFETY: every row was returned initialised by `row` (the pointer and length were checked).
    unsafe { out.set_len(len) };
    out
}

/// `row(r, slice)` on every row (of `row_len` elements) of `buf`, in parallel over blocks of
/// rows when the whole takes `work >= PARALLEL_MIN` element visits, each block about `CHUNK`
/// of them.
pub(crate) fn for_each_row<U: Send>(
    buf: &mut [U],
    row_len: usize,
    work: usize,
    row: impl Fn(usize, &mut [U]) + Sync,
) {
    if buf.is_empty() || row_len == 0 {
        return;
    }
    let work = work.max(buf.len());
    if work >= PARALLEL_MIN {
        let work_per_row = work / buf.len().div_ceil(row_len);
        let rows_per_task = (CHUNK / work_per_row.max(1)).max(1);
        buf.par_chunks_mut(row_len * rows_per_task)
            .enumerate()
            .for_each(|(t, block)| {
                for (k, r) in block.chunks_mut(row_len).enumerate() {
                    row(t * rows_per_task + k, r);
                }
            });
    } else {
        for (r, slice) in buf.chunks_mut(row_len).enumerate() {
            row(r, slice);
        }
    }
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
            crate::cpu::wide::wide!(out.iter_mut().zip(x).for_each(|(o, &x)| {
                o.write(f(x));
            }));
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
            .for_each(|((y, a), b)| update_chunk(y, a, b, &f));
    } else {
        update_chunk(y, a, b, &f);
    }
}

#[inline(always)]
fn update_chunk<T: Copy>(y: &mut [T], a: &[T], b: &[T], f: &impl Fn(T, T, T) -> T) {
    crate::cpu::wide::wide!(for i in 0..y.len() {
        y[i] = f(y[i], a[i], b[i]);
    })
}
