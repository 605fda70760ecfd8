//! `ln` for f32 as a branch-free polynomial the compiler vectorises, as `expf` does for `exp`:
//! libm's `logf` is an opaque scalar call. f64 keeps libm's `ln`.

use crate::maths::expf::fma;

/// `ln(x)` to within 1 ulp for every positive normal or subnormal `x`; `ln(0) = -inf`,
/// `ln(+inf) = +inf`, NaN for negative inputs and NaN.
///
/// `x = 2^e m` with `m` in `[sqrt(1/2), sqrt(2))`; with `f = m - 1` and `s = f / (2 + f)`,
/// `ln(m) = 2 atanh(s) = 2 s (1 + s^2/3 + s^4/5 + ...)`, and `|s| < 0.172` makes five terms enough.
#[inline(always)]
pub fn ln_f32(x: f32) -> f32 {
    const LN2_HI: f32 = 0.693_145_75;
    const LN2_LO: f32 = 1.428_606_8e-6;
    let (e, m) = split_exponent(x);
    // ln(1 + f) = 2 atanh(s) = 2s + s R with 2s = f - s f: the exact f leads, only the small
    // correction s (f - R) carries rounding.
    let f = m - 1.0;
    let s = f / (2.0 + f);
    let s2 = s * s;
    let series = [2.0 / 7.0, 2.0 / 5.0, 2.0 / 3.0]
        .iter()
        .fold(2.0 / 9.0, |acc, &c| fma(acc, s2, c));
    let ef = e as f32;
    let ln_m = f - s * (f - s2 * series);
    let r = fma(ef, LN2_HI, fma(ef, LN2_LO, ln_m));
    if x > 0.0 && x < f32::INFINITY {
        r
    } else if x > 0.0 {
        x // +inf
    } else if x == 0.0 {
        f32::NEG_INFINITY
    } else {
        f32::NAN // negative or NaN
    }
}

/// `(e, m)` with `x = 2^e m` and `m` in `[sqrt(1/2), sqrt(2))`, for positive finite `x`
/// (subnormals included; other inputs give a meaningless pair).
///
/// Subtracting the bits of sqrt(1/2) (rounded down) from x's bits leaves `e` in the top bits
/// (arithmetic shift) and m's mantissa offset by them in the low bits: integer ops alone, no
/// compare and select. Subnormals are scaled into the normal range first (exact).
#[inline(always)]
pub(crate) fn split_exponent(x: f32) -> (i32, f32) {
    const HALF_SQRT2: u32 = 0x3f35_04f3;
    let tiny = x < f32::MIN_POSITIVE;
    let xs = if tiny { x * 8_388_608.0 } else { x };
    let u = xs.to_bits().wrapping_sub(HALF_SQRT2);
    let e = (u as i32 >> 23) - if tiny { 23 } else { 0 };
    (e, f32::from_bits((u & 0x007f_ffff) + HALF_SQRT2))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::maths::expf::worst_ulp_error;

    #[test]
    fn within_one_ulp_of_the_exact_logarithm_from_subnormals_to_the_largest_float() {
        // Every 97th bit pattern of the positive finite floats (subnormals included).
        let inputs = (1u32..0x7f80_0000).step_by(97).map(f32::from_bits);
        let (worst, at) = worst_ulp_error(inputs, ln_f32, f64::ln);
        assert!(worst <= 1.0, "worst error {worst} ulp at {at:e}");
    }

    #[test]
    fn edges_zero_infinity_negative_and_nan() {
        assert_eq!(ln_f32(1.0), 0.0);
        assert_eq!(ln_f32(0.0), f32::NEG_INFINITY);
        assert_eq!(ln_f32(-0.0), f32::NEG_INFINITY);
        assert_eq!(ln_f32(f32::INFINITY), f32::INFINITY);
        assert!(ln_f32(-1.0).is_nan() && ln_f32(f32::NAN).is_nan());
        assert!(ln_f32(f32::NEG_INFINITY).is_nan());
        assert!((ln_f32(std::f32::consts::E) - 1.0).abs() <= f32::EPSILON);
        assert!((ln_f32(f32::MAX) as f64 - (f32::MAX as f64).ln()).abs() < 1e-5);
    }
}
