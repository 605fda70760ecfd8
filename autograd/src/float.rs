//! The element types a tensor can hold: `f32` for training, `f64` for exact gradient checks.

use std::fmt::{Debug, Display};
use std::iter::Sum;
use std::mem::MaybeUninit;
use std::ops::{Add, AddAssign, Div, DivAssign, Mul, MulAssign, Neg, Sub, SubAssign};

/// A real floating-point element type. Implemented for `f32` and `f64` only.
pub trait Float:
    Copy
    + Send
    + Sync
    + 'static
    + Default
    + PartialOrd
    + Debug
    + Display
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + AddAssign
    + SubAssign
    + MulAssign
    + DivAssign
    + Sum
{
    const ZERO: Self;
    const ONE: Self;
    /// NumPy's dtype string for this type in a little-endian `.npy` header.
    const NPY_DESCR: &'static str;
    /// Machine epsilon.
    const EPSILON: Self;

    fn from_f64(v: f64) -> Self;
    fn to_f64(self) -> f64;
    fn from_usize(v: usize) -> Self {
        Self::from_f64(v as f64)
    }
    /// For f32 the vectorisable polynomial of `expf` (within 2 ulp), for f64 libm's.
    fn exp(self) -> Self;
    /// For f32 the vectorisable polynomial of `lnf` (within 1 ulp), for f64 libm's.
    fn ln(self) -> Self;
    fn sqrt(self) -> Self;
    fn abs(self) -> Self;
    /// For f32 the vectorisable form of `powf` (within 1 ulp), for f64 libm's.
    fn powf(self, p: Self) -> Self;
    /// For f32 the vectorisable form of `tanhf` (within 2 ulp), for f64 libm's.
    fn tanh(self) -> Self;
    fn max(self, other: Self) -> Self;
    fn min(self, other: Self) -> Self;
    fn is_finite(self) -> bool;
    fn is_nan(self) -> bool;
    fn to_le_bytes_vec(values: &[Self]) -> Vec<u8>;
    fn from_le_bytes_slice(bytes: &[u8]) -> Vec<Self>;

    /// The f32 fast paths (kernels written for f32 only) see a slice as f32 through these:
    /// `Some` when `Self` is f32, `None` for any other element type.
    #[inline(always)]
    fn as_f32(_xs: &[Self]) -> Option<&[f32]> {
        None
    }
    /// `as_f32` for an output buffer not yet written.
    #[inline(always)]
    fn as_f32_uninit(_xs: &mut [MaybeUninit<Self>]) -> Option<&mut [MaybeUninit<f32>]> {
        None
    }
    /// An f32 fast path's result as `Self`: `Some` when `Self` is f32.
    #[inline(always)]
    fn from_f32_vec(_v: Vec<f32>) -> Option<Vec<Self>> {
        None
    }

    /// `dst (m x n) = alpha * op(a) * op(b) (+ dst if accumulate)` on row-major buffers, where
    /// `op` transposes when the flag is set; `a` is stored (m x k) or (k x m), `b` (k x n) or (n x k).
    #[allow(clippy::too_many_arguments)]
    fn gemm(
        dst: &mut [Self],
        a: &[Self],
        a_transposed: bool,
        b: &[Self],
        b_transposed: bool,
        mkn: (usize, usize, usize),
        alpha: Self,
        accumulate: bool,
        par: faer::Par,
    );

    /// `dst = alpha * lhs * rhs (+ dst if accumulate)` on faer views, for operands that are
    /// not dense row-major buffers (row bands of NCHW planes).
    fn gemm_view(
        dst: faer::MatMut<'_, Self>,
        lhs: faer::MatRef<'_, Self>,
        rhs: faer::MatRef<'_, Self>,
        alpha: Self,
        accumulate: bool,
        par: faer::Par,
    );
}

/// Shared body of the two `gemm` implementations: faer views over our own row-major buffers.
#[allow(clippy::too_many_arguments)]
fn faer_gemm<T: faer::traits::ComplexField + Copy>(
    dst: &mut [T],
    a: &[T],
    a_transposed: bool,
    b: &[T],
    b_transposed: bool,
    (m, k, n): (usize, usize, usize),
    alpha: T,
    accumulate: bool,
    par: faer::Par,
) {
    use faer::{MatMut, MatRef};
    let lhs = if a_transposed {
        MatRef::from_row_major_slice(a, k, m).transpose()
    } else {
        MatRef::from_row_major_slice(a, m, k)
    };
    let rhs = if b_transposed {
        MatRef::from_row_major_slice(b, n, k).transpose()
    } else {
        MatRef::from_row_major_slice(b, k, n)
    };
    let out = MatMut::from_row_major_slice_mut(dst, m, n);
    faer_gemm_view(out, lhs, rhs, alpha, accumulate, par);
}

/// `out = alpha * lhs * rhs (+ out if accumulate)` on faer views of any strides.
fn faer_gemm_view<T: faer::traits::ComplexField + Copy>(
    out: faer::MatMut<'_, T>,
    lhs: faer::MatRef<'_, T>,
    rhs: faer::MatRef<'_, T>,
    alpha: T,
    accumulate: bool,
    par: faer::Par,
) {
    let beta = if accumulate {
        faer::Accum::Add
    } else {
        faer::Accum::Replace
    };
    faer::linalg::matmul::matmul(out, beta, lhs, rhs, alpha, par);
    crate::cpu::simd_state::after_gemm(par);
}

// `inline(always)`: the element functions must be inlined into the loops that `wide!` compiles
// for AVX-512, or those loops call the AVX2 copy one element at a time.
macro_rules! impl_float {
    ($t:ty, $descr:expr, $exp:expr, $ln:expr, $tanh:expr, $powf:expr $(, $f32_views:item)*) => {
        impl Float for $t {
            const ZERO: Self = 0.0;
            const ONE: Self = 1.0;
            const NPY_DESCR: &'static str = $descr;
            const EPSILON: Self = <$t>::EPSILON;
            #[inline(always)]
            fn from_f64(v: f64) -> Self {
                v as $t
            }
            #[inline(always)]
            fn to_f64(self) -> f64 {
                self as f64
            }
            #[inline(always)]
            fn exp(self) -> Self {
                $exp(self)
            }
            #[inline(always)]
            fn ln(self) -> Self {
                $ln(self)
            }
            #[inline(always)]
            fn sqrt(self) -> Self {
                <$t>::sqrt(self)
            }
            #[inline(always)]
            fn abs(self) -> Self {
                <$t>::abs(self)
            }
            #[inline(always)]
            fn powf(self, p: Self) -> Self {
                $powf(self, p)
            }
            #[inline(always)]
            fn tanh(self) -> Self {
                $tanh(self)
            }
            #[inline(always)]
            fn max(self, other: Self) -> Self {
                <$t>::max(self, other)
            }
            #[inline(always)]
            fn min(self, other: Self) -> Self {
                <$t>::min(self, other)
            }
            #[inline(always)]
            fn is_finite(self) -> bool {
                <$t>::is_finite(self)
            }
            #[inline(always)]
            fn is_nan(self) -> bool {
                <$t>::is_nan(self)
            }
            fn to_le_bytes_vec(values: &[Self]) -> Vec<u8> {
                values.iter().flat_map(|v| v.to_le_bytes()).collect()
            }
            fn from_le_bytes_slice(bytes: &[u8]) -> Vec<Self> {
                const W: usize = std::mem::size_of::<$t>();
                bytes
                    .chunks_exact(W)
                    .map(|c| <$t>::from_le_bytes(c.try_into().expect("chunk of element width")))
                    .collect()
            }
            fn gemm(
                dst: &mut [Self],
                a: &[Self],
                a_transposed: bool,
                b: &[Self],
                b_transposed: bool,
                mkn: (usize, usize, usize),
                alpha: Self,
                accumulate: bool,
                par: faer::Par,
            ) {
                faer_gemm(
                    dst,
                    a,
                    a_transposed,
                    b,
                    b_transposed,
                    mkn,
                    alpha,
                    accumulate,
                    par,
                )
            }
            fn gemm_view(
                dst: faer::MatMut<'_, Self>,
                lhs: faer::MatRef<'_, Self>,
                rhs: faer::MatRef<'_, Self>,
                alpha: Self,
                accumulate: bool,
                par: faer::Par,
            ) {
                faer_gemm_view(dst, lhs, rhs, alpha, accumulate, par)
            }
            $($f32_views)*
        }
    };
}

impl_float!(
    f32,
    "<f4",
    crate::maths::expf::exp_f32,
    crate::maths::lnf::ln_f32,
    crate::maths::tanhf::tanh_f32,
    crate::maths::powf::pow_f32,
    #[inline(always)]
    fn as_f32(xs: &[f32]) -> Option<&[f32]> {
        Some(xs)
    },
    #[inline(always)]
    fn as_f32_uninit(xs: &mut [MaybeUninit<f32>]) -> Option<&mut [MaybeUninit<f32>]> {
        Some(xs)
    },
    #[inline(always)]
    fn from_f32_vec(v: Vec<f32>) -> Option<Vec<f32>> {
        Some(v)
    }
);
impl_float!(f64, "<f8", f64::exp, f64::ln, f64::tanh, f64::powf);
