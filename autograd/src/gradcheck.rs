//! Gradient checking: tape gradients against central finite differences, in f64.
//!
//! For a function `f(inputs) -> out` of any shape, the check differentiates the scalar
//! `L = sum(out * r)` for a fixed random `r` (a random direction probes every output), once
//! with the tape and once numerically, `dL/dx_j ~ (L(x_j + eps) - L(x_j - eps)) / (2 eps)`.

use crate::shape::strides;
use crate::{Result, Tape, Tensor};

#[derive(Clone, Copy, Debug)]
pub struct GradcheckOptions {
    /// Finite-difference step.
    pub eps: f64,
    /// Seed of the random output direction `r`.
    pub seed: u64,
}

impl Default for GradcheckOptions {
    fn default() -> Self {
        GradcheckOptions {
            eps: 1e-6,
            seed: 0x5eed,
        }
    }
}

/// The worst disagreement found for one input.
#[derive(Clone, Debug)]
pub struct InputCheck {
    pub input: usize,
    pub max_abs_error: f64,
    /// `max(0, |analytic - numeric| - noise) / max(|analytic|, |numeric|, floor)`, with `floor`
    /// = 1e-3 of the input's largest numeric gradient (and at least 1e-10), so entries that are
    /// zero up to rounding do not produce meaningless ratios, and `noise` = the rounding error
    /// of the finite difference itself, `16 eps_f64 sum|out * r| / step`, which no analytic
    /// gradient can be blamed for.
    pub max_rel_error: f64,
    /// Multi-index of the element with the largest relative error.
    pub worst_index: Vec<usize>,
    pub analytic: f64,
    pub numeric: f64,
}

#[derive(Clone, Debug)]
pub struct GradcheckReport {
    pub inputs: Vec<InputCheck>,
}

impl GradcheckReport {
    pub fn max_rel_error(&self) -> f64 {
        self.inputs
            .iter()
            .map(|c| c.max_rel_error)
            .fold(0.0, f64::max)
    }

    pub fn max_abs_error(&self) -> f64 {
        self.inputs
            .iter()
            .map(|c| c.max_abs_error)
            .fold(0.0, f64::max)
    }

    /// Ok if every input is within `rel_tol`; otherwise a message naming the worst element.
    pub fn check(&self, rel_tol: f64) -> std::result::Result<(), String> {
        for c in &self.inputs {
            if c.max_rel_error > rel_tol || c.max_rel_error.is_nan() {
                return Err(format!(
                    "input {} at {:?}: analytic {:e} vs numeric {:e} (rel {:e}, abs {:e})",
                    c.input, c.worst_index, c.analytic, c.numeric, c.max_rel_error, c.max_abs_error
                ));
            }
        }
        Ok(())
    }
}

/// Compares the tape's gradient of `f` with finite differences for every input.
pub fn gradcheck(
    f: impl Fn(&[Tensor<f64>]) -> Result<Tensor<f64>>,
    inputs: &[Tensor<f64>],
    opts: GradcheckOptions,
) -> Result<GradcheckReport> {
    let tape = Tape::<f64>::new();
    let leaves: Vec<Tensor<f64>> = inputs.iter().map(|x| tape.leaf(x)).collect();
    let out = f(&leaves)?;
    let r = Tensor::<f64>::uniform(out.shape(), -1.0, 1.0, opts.seed);
    let loss = out.mul(&r)?.sum()?;
    let analytic: Vec<Option<Tensor<f64>>> = if loss.is_tracked() {
        let grads = tape.backward(&loss)?;
        leaves.iter().map(|l| grads.get(l).cloned()).collect()
    } else {
        vec![None; inputs.len()]
    };
    let magnitude: f64 = out
        .data()
        .iter()
        .zip(r.data())
        .map(|(a, b)| (a * b).abs())
        .sum();
    let noise = 16.0 * f64::EPSILON * magnitude.max(f64::MIN_POSITIVE) / opts.eps;
    let project = |xs: &[Tensor<f64>]| -> Result<f64> {
        let out = f(xs)?;
        Ok(out.data().iter().zip(r.data()).map(|(a, b)| a * b).sum())
    };
    let mut report = Vec::with_capacity(inputs.len());
    for (i, x) in inputs.iter().enumerate() {
        let mut numeric = vec![0.0; x.numel()];
        for (j, slot) in numeric.iter_mut().enumerate() {
            let shifted = |delta: f64| -> Result<f64> {
                let mut xs: Vec<Tensor<f64>> = inputs.to_vec();
                let mut v = x.data().to_vec();
                v[j] += delta;
                xs[i] = Tensor::from_parts(v, x.shape().to_vec());
                project(&xs)
            };
            *slot = (shifted(opts.eps)? - shifted(-opts.eps)?) / (2.0 * opts.eps);
        }
        let zeros = vec![0.0; x.numel()];
        let a = analytic[i].as_ref().map_or(&zeros[..], |t| t.data());
        report.push(compare(i, a, &numeric, x.shape(), noise));
    }
    Ok(GradcheckReport { inputs: report })
}

fn compare(
    input: usize,
    analytic: &[f64],
    numeric: &[f64],
    shape: &[usize],
    noise: f64,
) -> InputCheck {
    let scale = numeric.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let floor = (1e-3 * scale).max(1e-10);
    let mut check = InputCheck {
        input,
        max_abs_error: 0.0,
        max_rel_error: 0.0,
        worst_index: vec![0; shape.len()],
        analytic: analytic.first().copied().unwrap_or(0.0),
        numeric: numeric.first().copied().unwrap_or(0.0),
    };
    let st = strides(shape);
    for (j, (&a, &n)) in analytic.iter().zip(numeric).enumerate() {
        let abs = (a - n).abs();
        let rel = (abs - noise).max(0.0) / a.abs().max(n.abs()).max(floor);
        check.max_abs_error = check.max_abs_error.max(abs);
        if rel > check.max_rel_error || rel.is_nan() {
            check.max_rel_error = rel;
            check.worst_index = st.iter().zip(shape).map(|(s, d)| (j / s) % d).collect();
            check.analytic = a;
            check.numeric = n;
        }
    }
    check
}
