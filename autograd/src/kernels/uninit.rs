//! Slices of `MaybeUninit` written whole and handed back initialised: the safe way for the
//! fill kernels' row closures to prove that they wrote every element.

use std::mem::MaybeUninit;

/// Writes `value` to every element of `dst` and returns it initialised.
pub(crate) fn init_fill<T: Copy>(dst: &mut [MaybeUninit<T>], value: T) -> &mut [T] {
    init_with(dst, || value)
}

/// Writes `next()` to the elements of `dst` in order and returns it initialised.
pub(crate) fn init_with<T>(dst: &mut [MaybeUninit<T>], mut next: impl FnMut() -> T) -> &mut [T] {
    dst.iter_mut().for_each(|e| {
        e.write(next());
    });
    // SAFETY: every element was written just above.
    unsafe { &mut *(dst as *mut [MaybeUninit<T>] as *mut [T]) }
}

/// Writes `src` at `dst[at..at + src.len()]` and `fill` around it, and returns `dst` initialised.
pub(crate) fn init_window<'a, T: Copy>(
    dst: &'a mut [MaybeUninit<T>],
    at: usize,
    src: &[T],
    fill: T,
) -> &'a mut [T] {
    let (before, rest) = dst.split_at_mut(at);
    let (window, after) = rest.split_at_mut(src.len());
    init_fill(before, fill);
    window.write_copy_of_slice(src);
    init_fill(after, fill);
    // SAFETY: the three parts, which cover `dst`, were all written just above.
    unsafe { &mut *(dst as *mut [MaybeUninit<T>] as *mut [T]) }
}
