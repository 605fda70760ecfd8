//! `exp` for f32 as a branch-free polynomial the compiler vectorises. libm's `expf` is an
//! opaque scalar call, so every loop over `exp` (softmax, the random walk's N^2 affinities,
//! sigmoid, the losses) ran one element at a time; this runs 8 per instruction with AVX2.
//! f64 keeps libm's correctly rounded `exp`, which the 1e-12 equivalence tests rely on.

/// `exp(x)` to within 2 ulp of the exact value for normal results; overflow gives +inf,
/// underflow 0 (or a denormal, which the kernels' FTZ mode flushes), NaN stays NaN.
///
/// `x = n ln2 + r` with `|r| <= ln2 / 2`; a degree-6 Taylor polynomial gives `exp(r)`; `2^n` is
/// built in the exponent bits, in two halves so that neither leaves the normal range.
#[inline(always)]
pub fn exp_f32(x: f32) -> f32 {
    const LOG2E: f32 = std::f32::consts::LOG2_E;
    const LN2_HI: f32 = 0.693_145_75;
    const LN2_LO: f32 = 1.428_606_8e-6;
    // Adding 1.5 * 2^23 rounds to the nearest integer, which lands in the low mantissa bits.
    const ROUND: f32 = 12_582_912.0;
    // Beyond these, exp is 0 or +inf in f32 anyway; clamp keeps NaN a NaN.
    let xc = x.clamp(-104.0, 89.0);
    let t = fma(xc, LOG2E, ROUND);
    let n = t - ROUND;
    let r = fma(-n, LN2_LO, fma(-n, LN2_HI, xc));
    // Horner's rule for the Taylor coefficients 1, 1, 1/2!, ..., 1/6!.
    let p = [1.0 / 120.0, 1.0 / 24.0, 1.0 / 6.0, 0.5, 1.0, 1.0]
        .iter()
        .fold(1.0 / 720.0, |acc, &c| fma(acc, r, c));
    // The integer n, read from t's bits with integer ops (a float-to-int cast would not
    // vectorise: Rust's cast saturates and maps NaN to 0, lane by lane).
    let ni = t.to_bits().wrapping_sub(ROUND.to_bits()) as i32;
    let n1 = ni >> 1;
    let n2 = ni - n1;
    let pow2 = |k: i32| f32::from_bits(((k + 127) as u32) << 23);
    p * pow2(n1) * pow2(n2)
}

/// `a * b + c`, fused where the build targets FMA. Rust never contracts `a * b + c` by
/// itself, and without FMA `mul_add` is a slow libm call, so the choice is made here (for the
/// f32 polynomials of `expf`, `lnf` and `tanhf`).
#[inline(always)]
pub(crate) fn fma(a: f32, b: f32, c: f32) -> f32 {
    if cfg!(target_feature = "fma") {
        a.mul_add(b, c)
    } else {
        a * b + c
    }
}

/// `|got - want|` in units in the last place of the f32 nearest `want` (at least the smallest
/// normal's ulp): the accuracy measure of the f32 polynomials' tests.
#[cfg(test)]
pub(crate) fn ulp_error(got: f32, want: f64) -> f64 {
    let w = (want.abs() as f32).max(f32::MIN_POSITIVE).to_bits();
    let ulp = f32::from_bits(w + 1) as f64 - f32::from_bits(w) as f64;
    (got as f64 - want).abs() / ulp
}

/// The largest `ulp_error` of `ours` against `exact` over `inputs`, and where it occurs.
#[cfg(test)]
pub(crate) fn worst_ulp_error(
    inputs: impl Iterator<Item = f32>,
    ours: impl Fn(f32) -> f32,
    exact: impl Fn(f64) -> f64,
) -> (f64, f32) {
    inputs.fold((0.0, 0.0), |(worst, at), x| {
        let err = ulp_error(ours(x), exact(x as f64));
        if err > worst {
            (err, x)
        } else {
            (worst, at)
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn within_two_ulp_of_the_exact_exponential_over_the_normal_range() {
        let mut worst = 0.0f64;
        for i in 0..400_000 {
            let x = -87.0 + (i as f32) * (88.0 + 87.0) / 400_000.0;
            let want = (x as f64).exp();
            let got = exp_f32(x) as f64;
            worst = worst.max((got - want).abs() / want);
        }
        assert!(worst < 2.5e-7, "worst relative error {worst:e}");
    }

    #[test]
    fn edges_overflow_underflow_and_nan() {
        assert_eq!(exp_f32(0.0), 1.0);
        assert!((exp_f32(1.0) / std::f32::consts::E - 1.0).abs() < 2.5e-7);
        assert_eq!(exp_f32(f32::NEG_INFINITY), 0.0);
        assert_eq!(exp_f32(-200.0), 0.0);
        assert_eq!(exp_f32(f32::INFINITY), f32::INFINITY);
        assert_eq!(exp_f32(100.0), f32::INFINITY);
        let near_max = exp_f32(88.7);
        assert!(
            near_max.is_finite() && (near_max as f64 / (88.7f32 as f64).exp() - 1.0).abs() < 3e-7
        );
        assert!(exp_f32(f32::NAN).is_nan());
    }
}
