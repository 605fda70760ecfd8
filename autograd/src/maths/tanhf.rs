//! `tanh` for f32 as a branch-free computation the compiler vectorises (libm's `tanhf` is an
//! opaque scalar call, 0.7 GB/s over a 16 MiB tensor here). f64 keeps libm's `tanh`.

use crate::maths::expf::{exp_f32, fma};

/// `tanh(x)` to within 2 ulp; NaN stays NaN, +-inf give +-1.
///
/// For `|x| >= 0.625`, `1 - 2 / (exp(2|x|) + 1)` (the subtraction loses at most a bit there,
/// as the result is above 0.55); below, `x + x^3 P(x^2)` with `P` of degree 4 fitted for
/// relative error on `[0, 0.625]` (by `scripts/fit_tanh_series.py`; within 1e-8, a sixth of
/// an ulp, with its f32 coefficients, where the Taylor series needed ten terms for the same).
#[inline(always)]
pub fn tanh_f32(x: f32) -> f32 {
    const P: [f32; 5] = [
        -0.333_332_8,
        0.133_314_43,
        -0.053_739_782,
        0.020_639_315,
        -0.005_705_247,
    ];
    let a = x.abs();
    let big = 1.0 - 2.0 / (exp_f32(2.0 * a) + 1.0);
    let a2 = a * a;
    let p = P[..4].iter().rev().fold(P[4], |acc, &c| fma(acc, a2, c));
    let small = fma(a * a2, p, a);
    let r = if a < 0.625 { small } else { big };
    r.copysign(x)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::maths::expf::worst_ulp_error;

    #[test]
    fn within_two_ulp_of_the_exact_tanh() {
        // Every 61st bit pattern from the smallest subnormal to 20, both signs.
        let inputs = (1u32..0x41a0_0000)
            .step_by(61)
            .map(f32::from_bits)
            .flat_map(|x| [x, -x]);
        let (worst, at) = worst_ulp_error(inputs, tanh_f32, f64::tanh);
        assert!(worst <= 2.0, "worst error {worst} ulp at {at:e}");
    }

    #[test]
    fn edges_signs_infinities_and_nan() {
        assert_eq!(tanh_f32(0.0), 0.0);
        assert!(tanh_f32(-0.0).is_sign_negative());
        assert_eq!(tanh_f32(f32::INFINITY), 1.0);
        assert_eq!(tanh_f32(f32::NEG_INFINITY), -1.0);
        assert_eq!(tanh_f32(100.0), 1.0);
        assert!(tanh_f32(f32::NAN).is_nan());
    }
}
