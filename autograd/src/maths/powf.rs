//! `powf` for f32 as a branch-free computation the compiler vectorises (libm's `powf` is an
//! opaque scalar call, 2.3 GB/s over a 16 MiB tensor here). f64 keeps libm's `powf`.
//!
//! `x^p = exp(p ln x)` loses `|p ln x|` ulp of relative accuracy for every ulp of absolute
//! error in `ln x`, and `|p ln x|` reaches 104 before the result leaves f32's range: built from
//! f32 polynomials this would be off by up to ~40 ulp. So `ln` and `exp` run here in f64, where
//! their errors are far below f32's half ulp, and the result is rounded to f32 once.

/// `|x|^p` for finite `x > 0` and any `p`, in f64, before the signs and special values.
#[inline(always)]
fn pow_positive(x: f32, p: f32) -> f64 {
    const LN2: f64 = std::f64::consts::LN_2;
    // `x = 2^e m` with `m` in `[sqrt(1/2), sqrt(2))`, in f32 bits (16 lanes a vector).
    let (e, m) = crate::maths::lnf::split_exponent(x);
    // ln(m) = 2 atanh(s), s = (m - 1) / (m + 1), |s| < 0.172: the series to s^11 leaves a
    // relative error under 5e-11 (its next term), so |p ln x| <= 104 costs under 1e-8 (a
    // sixth of an f32 ulp).
    // The division runs in f32 (16 lanes, a quarter of f64's divider time per value); one
    // Newton step in f64 takes its 2^-23 relative error to 2^-46.
    let f32_f = m - 1.0; // exact
    let r0 = (1.0 / (2.0 + f32_f)) as f64;
    let (f, d) = (f32_f as f64, 2.0 + f32_f as f64);
    let r = fma64(r0, fma64(-d, r0, 1.0), r0);
    let s = f * r;
    let s2 = s * s;
    let series = [1.0 / 9.0, 1.0 / 7.0, 1.0 / 5.0, 1.0 / 3.0, 1.0]
        .iter()
        .fold(1.0 / 11.0, |acc, &c| fma64(acc, s2, c));
    let ln_x = fma64(e as f64, LN2, 2.0 * s * series);
    exp_f64(p as f64 * ln_x)
}

/// `exp(y)` in f64 to about 1e-10 relative for `y` in f32's range of results: below `-104`
/// the f32 result is 0, above 89 it is +inf, and the clamp keeps both (and NaN) so.
#[inline(always)]
fn exp_f64(y: f64) -> f64 {
    const LOG2E: f64 = std::f64::consts::LOG2_E;
    const LN2: f64 = std::f64::consts::LN_2;
    // Adding 1.5 * 2^52 rounds to the nearest integer, which lands in the low mantissa bits.
    const ROUND: f64 = 6_755_399_441_055_744.0;
    let yc = y.clamp(-104.0, 89.0);
    let t = fma64(yc, LOG2E, ROUND);
    let n = t - ROUND;
    let r = fma64(-n, LN2, yc);
    // Taylor to r^8 for |r| <= ln2 / 2: the next term is under 2.2e-10 of the result.
    let q = [
        1.0 / 5040.0,
        1.0 / 720.0,
        1.0 / 120.0,
        1.0 / 24.0,
        1.0 / 6.0,
        0.5,
        1.0,
        1.0,
    ]
    .iter()
    .fold(1.0 / 40320.0, |acc, &c| fma64(acc, r, c));
    // |n| <= 151, so 2^n is a normal f64 built directly in the exponent bits.
    let ni = t.to_bits().wrapping_sub(ROUND.to_bits()) as i64;
    q * f64::from_bits(((ni + 1023) as u64) << 52)
}

/// `x^p` as C's `powf` (and PyTorch) defines it, to within 1 ulp: negative `x` to an integer
/// power takes the sign of `x^p`, finite negative `x` to any other power is NaN; `x^0 = 1^p = 1` even for NaN; zeros
/// and infinities to positive and negative powers give 0 and inf with the right sign.
#[inline(always)]
pub fn pow_f32(x: f32, p: f32) -> f32 {
    // Properties of the exponent: hoisted out of a loop over `x`.
    let p_integer = p == p.trunc();
    let p_odd = p_integer && (p * 0.5) != (p * 0.5).trunc();
    let a = x.abs();
    let magnitude = if a > 0.0 && a < f32::INFINITY {
        pow_positive(a, p) as f32
    } else if (a == 0.0) == (p > 0.0) {
        0.0 // 0 to a positive power, inf to a negative one
    } else {
        f32::INFINITY // and the other way round (NaN `a` is sorted out below)
    };
    // Negative x (-0 and -inf included) to an odd power: the sign of x.
    let signed = if x.is_sign_negative() && p_odd {
        -magnitude
    } else {
        magnitude
    };
    if x == 1.0 || p == 0.0 || (a == 1.0 && p.is_infinite()) {
        1.0
    } else if x.is_nan() || p.is_nan() || (x < 0.0 && x > f32::NEG_INFINITY && !p_integer) {
        f32::NAN
    } else {
        signed
    }
}

/// `a * b + c` in f64, fused where the build targets FMA (as `expf::fma` for f32).
#[inline(always)]
fn fma64(a: f64, b: f64, c: f64) -> f64 {
    if cfg!(target_feature = "fma") {
        a.mul_add(b, c)
    } else {
        a * b + c
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::maths::expf::worst_ulp_error;

    /// The exact value of `x^p` for `f32` operands, for comparing with: f64's `powf` is within
    /// an f64 ulp, 2^-29 of an f32 one.
    fn exact(x: f32, p: f32) -> f64 {
        (x as f64).powf(p as f64)
    }

    #[test]
    fn within_one_ulp_across_bases_and_exponents() {
        let exponents = [
            1.5, -1.5, 0.5, 2.0, 3.0, -1.0, 0.3, -2.7, 7.25, 0.001, 12.5, -33.3, 100.0,
        ];
        for p in exponents {
            // Every 197th positive bit pattern whose result f32 can hold (subnormals included).
            let inputs = (1u32..0x7f80_0000)
                .step_by(197)
                .map(f32::from_bits)
                .filter(|&x| {
                    let want = exact(x, p).abs();
                    want >= f32::from_bits(1) as f64 && want <= f32::MAX as f64
                });
            let (worst, at) = worst_ulp_error(inputs, |x| pow_f32(x, p), |x| x.powf(p as f64));
            assert!(worst <= 1.0, "p = {p}: worst error {worst} ulp at {at:e}");
        }
    }

    #[test]
    fn large_exponents_near_one() {
        // Here |p ln x| is large while ln x is tiny: the case f32 logarithms get wrong.
        for (x, p) in [
            (1.000_001f32, 80_000.0f32),
            (0.999_9, -800_000.0),
            (1.01, 8000.0),
        ] {
            let want = exact(x, p);
            let got = pow_f32(x, p) as f64;
            assert!(
                (got - want).abs() <= want * 1.2e-7,
                "{x}^{p}: {got:e} vs {want:e}"
            );
        }
    }

    #[test]
    fn signs_zeros_infinities_and_nan_as_c_powf() {
        let inf = f32::INFINITY;
        let cases = [
            (-2.0, 3.0),
            (-2.0, 2.0),
            (-2.0, 0.5),
            (-2.0, -3.0),
            (0.0, 2.0),
            (-0.0, 3.0),
            (-0.0, 2.0),
            (0.0, -1.0),
            (-0.0, -3.0),
            (-0.0, -2.0),
            (inf, 2.0),
            (inf, -2.0),
            (-inf, 3.0),
            (-inf, -3.0),
            (-inf, 0.5),
            (f32::NAN, 0.0),
            (f32::NAN, 2.0),
            (1.0, f32::NAN),
            (2.0, f32::NAN),
            (-1.0, inf),
            (0.5, inf),
            (2.0, inf),
            (2.0, -inf),
            (1e30, 3.0),
            (1e-30, 3.0),
            (3.0, 0.0),
            (1e-45, 0.5),
        ];
        for (x, p) in cases {
            let (got, want) = (pow_f32(x, p), x.powf(p));
            assert!(
                got.to_bits() == want.to_bits() || (got.is_nan() && want.is_nan()),
                "{x}^{p}: {got:e} vs libm {want:e}"
            );
        }
    }
}
