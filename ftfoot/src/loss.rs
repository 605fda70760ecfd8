//! The four training losses of the reference (docs/method.md §3), composed
//! from tape ops so that each one's gradient is exact and can be studied on its own.

use autograd::{Float, Result, Tensor};

/// Weights of the total loss `ss * L_ss + se * L_se + ce * L_ce + sn * L_sn`, and of the
/// unlabeled pixels inside L_ce.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LossWeights {
    pub ss: f64,
    pub se: f64,
    pub ce: f64,
    pub sn: f64,
    /// L_ce = mean CE over the footprint + `ce_negative` x mean CE over the other pixels (the
    /// reference's SegLoss ratio, [`NEGATIVE_RATIO`]).
    pub ce_negative: f64,
}

impl LossWeights {
    /// The reference's RELLIS-3D configuration (footprint CE weighted 5).
    pub const RELLIS: LossWeights = LossWeights {
        ss: 1.0,
        se: 1.0,
        ce: 5.0,
        sn: 1.0,
        ce_negative: NEGATIVE_RATIO,
    };
    /// The reference's ORFD configuration (all terms weighted 1).
    pub const ORFD: LossWeights = LossWeights {
        ss: 1.0,
        se: 1.0,
        ce: 1.0,
        sn: 1.0,
        ce_negative: NEGATIVE_RATIO,
    };
}

/// The ORFD weights, so that a config's `[loss]` section may set only the terms it changes.
impl Default for LossWeights {
    fn default() -> Self {
        LossWeights::ORFD
    }
}

/// The reference's weight of the unlabeled (negative) pixels in the footprint cross-entropy.
pub const NEGATIVE_RATIO: f64 = 0.1;

/// L_sn: per image, the RMSE over valid elements (target > -1), then the mean over the batch.
/// `pred` and `target` are (B, 3, H, W); an image with no valid element contributes 0.
pub fn surface_normal_rmse<T: Float>(pred: &Tensor<T>, target: &Tensor<T>) -> Result<Tensor<T>> {
    let valid = mask_where(target, |t| t > -1.0);
    let diff = pred.sub(target)?.mul(&valid)?;
    let sq = diff.mul(&diff)?.sum_axes(&[1, 2, 3], false)?;
    let counts = valid.sum_axes(&[1, 2, 3], false)?;
    // max(count, 1) keeps an empty image at 0 instead of 0/0.
    let counts = Tensor::from_vec(
        counts.data().iter().map(|c| c.max(T::ONE)).collect(),
        counts.shape(),
    )?;
    // sqrt has an infinite derivative at 0: a perfect image gets a tiny floor instead.
    sq.div(&counts)?.add_scalar(1e-12)?.sqrt()?.mean()
}

/// L_ce: 2-class cross-entropy of `logits` (B, 2, H, W) against the footprint `label`
/// (B, H, W) in {0, 1}: mean over footprint pixels + `negative` x mean over the rest (the
/// reference: [`NEGATIVE_RATIO`]); a term whose pixel set is empty is 0.
pub fn footprint_cross_entropy<T: Float>(
    logits: &Tensor<T>,
    label: &Tensor<T>,
    negative: f64,
) -> Result<Tensor<T>> {
    let log_p = logits.log_softmax(1)?;
    let (b, h, w) = (label.shape()[0], label.shape()[1], label.shape()[2]);
    let pos = mask_where(label, |v| v > 0.0).reshape(&[b, 1, h, w])?;
    let neg = pos.rsub_scalar(1.0)?;
    let ce_pos = log_p.narrow(1, 1, 1)?.neg()?;
    let ce_neg = log_p.narrow(1, 0, 1)?.neg()?;
    let mean_over = |ce: &Tensor<T>, m: &Tensor<T>| -> Result<Tensor<T>> {
        let n = m.data().iter().filter(|v| **v > T::ZERO).count();
        if n == 0 {
            return Ok(Tensor::scalar(T::ZERO));
        }
        ce.mul(m)?.sum()?.mul_scalar(1.0 / n as f64)
    };
    mean_over(&ce_pos, &pos)?.add(&mean_over(&ce_neg, &neg)?.mul_scalar(negative)?)
}

/// L_se: the mean entropy of the 2-class prediction, weighted per pixel by `weight` (B, H, W)
/// when given (the reference's 1 - superpixel boundary / 255), else uniformly.
pub fn entropy<T: Float>(logits: &Tensor<T>, weight: Option<&Tensor<T>>) -> Result<Tensor<T>> {
    let p = logits.softmax(1)?;
    let log_p = logits.log_softmax(1)?;
    let h = p.mul(&log_p)?.sum_axes(&[1], false)?.neg()?; // (B, H, W)
    match weight {
        None => h.mean(),
        Some(w) => {
            let total: f64 = w.data().iter().map(|v| v.to_f64()).sum();
            h.mul(w)?
                .sum()?
                .mul_scalar(1.0 / total.max(f64::MIN_POSITIVE))
        }
    }
}

/// L_ss: mean squared difference between `feat` and the (detached) target feature.
pub fn consistency<T: Float>(feat: &Tensor<T>, target: &Tensor<T>) -> Result<Tensor<T>> {
    let d = feat.sub(&target.detach())?;
    d.mul(&d)?.mean()
}

/// A constant 0/1 tensor of `t`'s shape marking where `keep(value)` holds.
fn mask_where<T: Float>(t: &Tensor<T>, keep: impl Fn(f64) -> bool) -> Tensor<T> {
    let v = t
        .data()
        .iter()
        .map(|x| if keep(x.to_f64()) { T::ONE } else { T::ZERO })
        .collect();
    Tensor::from_vec(v, t.shape()).expect("same element count as the source")
}
