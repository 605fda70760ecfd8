//! Losses, each fused into one forward kernel and one backward kernel: mean squared error,
//! cross-entropy over a class axis (with per-element weights and an ignore mask) and binary
//! cross-entropy with logits (with weights and PyTorch's `pos_weight`).
//!
//! Weights, masks and class indices are constants: a weight tensor that is recorded on a tape
//! is refused rather than silently left without a gradient.

use crate::ops::broadcast::binary_kernel;
use crate::ops::elementwise::sigmoid;
use crate::ops::softmax::{axis_view, softmax_kernel};
use crate::shape::{broadcast_shapes, normalize_axis};
use crate::tape::{needs_grad, record};
use crate::{Error, Float, Result, Tensor};

/// How per-element losses become the result, as PyTorch's `reduction` argument.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Reduction {
    /// One loss per element (the shape of the target).
    None,
    /// The sum of the element losses, a 0-d tensor.
    Sum,
    /// The (weighted) mean of the element losses, a 0-d tensor.
    #[default]
    Mean,
}

/// The optional arguments of [`Tensor::cross_entropy`].
#[derive(Clone, Copy, Debug)]
pub struct CrossEntropyOptions<'a, T: Float> {
    /// The axis of `logits` holding the classes (PyTorch: 1 for `(N, C, ...)` inputs).
    pub class_axis: isize,
    /// A weight per target element, broadcastable to the target shape. With `Mean`, the result
    /// is `sum(w * loss) / sum(w)` over the kept elements, so `w = class_weight[target]`
    /// reproduces PyTorch's `weight=` exactly.
    pub weights: Option<&'a Tensor<T>>,
    /// `true` where the target element is ignored (PyTorch's `ignore_index`, as a mask): it
    /// adds no loss, no weight to the mean, and its class index is not checked.
    pub ignore: Option<&'a [bool]>,
    pub reduction: Reduction,
}

impl<T: Float> Default for CrossEntropyOptions<'_, T> {
    fn default() -> Self {
        CrossEntropyOptions {
            class_axis: 1,
            weights: None,
            ignore: None,
            reduction: Reduction::Mean,
        }
    }
}

/// The optional arguments of [`Tensor::bce_with_logits`], as in
/// `torch.nn.functional.binary_cross_entropy_with_logits`.
#[derive(Clone, Copy, Debug, Default)]
pub struct BceOptions<'a, T: Float> {
    /// A weight per element, broadcastable to the input shape.
    pub weight: Option<&'a Tensor<T>>,
    /// The weight of the positive term, broadcastable to the input shape (typically one per
    /// class along the last axis).
    pub pos_weight: Option<&'a Tensor<T>>,
    pub reduction: Reduction,
}

/// A constant weight tensor expanded to `shape`, or an error if it does not broadcast to it or
/// is recorded on a tape.
fn constant_weights<T: Float>(
    op: &'static str,
    w: Option<&Tensor<T>>,
    shape: &[usize],
) -> Result<Option<Vec<T>>> {
    let Some(w) = w else { return Ok(None) };
    if w.is_tracked() {
        return Err(Error::invalid(
            op,
            "weights are constants here and must not require a gradient (detach them)",
        ));
    }
    if broadcast_shapes(op, w.shape(), shape)? != shape {
        return Err(Error::ShapeMismatch {
            op,
            lhs: w.shape().to_vec(),
            rhs: shape.to_vec(),
        });
    }
    let zero = [T::ZERO];
    Ok(Some(binary_kernel(
        w.data(),
        w.shape(),
        &zero,
        &[],
        shape,
        |w, _| w,
    )))
}

/// The reduced result of per-element `losses`, with `denom` the divisor of the mean.
fn reduce<T: Float>(losses: Vec<T>, shape: &[usize], reduction: Reduction, denom: T) -> Tensor<T> {
    match reduction {
        Reduction::None => Tensor::from_parts(losses, shape.to_vec()),
        Reduction::Sum => Tensor::scalar(losses.iter().copied().sum()),
        Reduction::Mean => Tensor::scalar(mean_of(losses.iter().copied().sum(), denom)),
    }
}

/// `total / denom`, and 0 (not PyTorch's NaN) when nothing was counted, so an empty mask adds
/// nothing to a training loss.
fn mean_of<T: Float>(total: T, denom: T) -> T {
    if denom == T::ZERO {
        T::ZERO
    } else {
        total / denom
    }
}

/// The gradient of element `j`'s loss from the gradient `g` of the reduced result.
fn element_grad<T: Float>(g: &[T], j: usize, reduction: Reduction, denom: T) -> T {
    match reduction {
        Reduction::None => g[j],
        Reduction::Sum => g[0],
        Reduction::Mean => mean_of(g[0], denom),
    }
}

/// `log(1 + e)` accurate for tiny `e` (Goldberg's trick; `Float` has no `ln_1p`).
fn log1p<T: Float>(e: T) -> T {
    let u = T::ONE + e;
    if u == T::ONE {
        e
    } else {
        u.ln() * e / (u - T::ONE)
    }
}

/// `(softplus(x), softplus(-x))` with `softplus(x) = log(1 + exp(x))` computed without overflow, sharing one `exp`: `max(±x, 0) + log(1 + exp(-|x|))`.
fn softplus_pair<T: Float>(x: T) -> (T, T) {
    let tail = log1p((-x.abs()).exp());
    (x.max(T::ZERO) + tail, (-x).max(T::ZERO) + tail)
}

impl<T: Float> Tensor<T> {
    /// Mean squared error `mean((self - target)^2)`; shapes must be equal.
    pub fn mse(&self, target: &Tensor<T>) -> Result<Tensor<T>> {
        self.mse_with(target, Reduction::Mean)
    }

    /// Squared error `(self - target)^2` with the given reduction, as `F.mse_loss`. Both
    /// operands receive gradients.
    pub fn mse_with(&self, target: &Tensor<T>, reduction: Reduction) -> Result<Tensor<T>> {
        if self.shape() != target.shape() {
            return Err(Error::ShapeMismatch {
                op: "mse",
                lhs: self.shape().to_vec(),
                rhs: target.shape().to_vec(),
            });
        }
        let diff: Vec<T> = self
            .data()
            .iter()
            .zip(target.data())
            .map(|(&p, &t)| p - t)
            .collect();
        let squares: Vec<T> = diff.iter().map(|&d| d * d).collect();
        let shape = self.shape().to_vec();
        let denom = T::from_usize(diff.len());
        let y = reduce(squares, &shape, reduction, denom);
        if !needs_grad(&[self, target]) {
            return Ok(y);
        }
        record("mse", y, &[self, target], move |g, needs| {
            let two = T::from_f64(2.0);
            let dp: Vec<T> = diff
                .iter()
                .enumerate()
                .map(|(j, &d)| two * d * element_grad(&g, j, reduction, denom))
                .collect();
            let dt = needs[1].then(|| dp.iter().map(|&v| -v).collect());
            vec![needs[0].then_some(dp), dt]
        })
    }

    /// Cross-entropy of `self` (logits with classes along `opts.class_axis`) against class
    /// indices `targets` (row-major over the logits' shape without the class axis), as
    /// `F.cross_entropy`: `loss = -w * log_softmax(logits)[target]`.
    pub fn cross_entropy(
        &self,
        targets: &[usize],
        opts: &CrossEntropyOptions<T>,
    ) -> Result<Tensor<T>> {
        let op = "cross_entropy";
        let a = normalize_axis(op, opts.class_axis, self.rank())?;
        let view @ (outer, classes, inner) = axis_view(self.shape(), a);
        let mut target_shape = self.shape().to_vec();
        target_shape.remove(a);
        let count = outer * inner;
        if targets.len() != count {
            return Err(Error::ElementCount {
                op,
                len: targets.len(),
                shape: target_shape,
            });
        }
        if let Some(mask) = opts.ignore {
            if mask.len() != count {
                return Err(Error::ElementCount {
                    op: "cross_entropy ignore mask",
                    len: mask.len(),
                    shape: target_shape,
                });
            }
        }
        let weights = constant_weights(op, opts.weights, &target_shape)?;
        let kept = |j: usize| opts.ignore.is_none_or(|m| !m[j]);
        let weight = |j: usize| weights.as_ref().map_or(T::ONE, |w| w[j]);
        if let Some(j) = (0..count).find(|&j| kept(j) && targets[j] >= classes) {
            return Err(Error::invalid(
                op,
                format!(
                    "target {} at element {j} is not a class index below {classes}",
                    targets[j]
                ),
            ));
        }
        let log_probs = softmax_kernel(self.data(), view, true);
        // Per-element coefficient: the weight where kept, 0 where ignored.
        let coef: Vec<T> = (0..count)
            .map(|j| if kept(j) { weight(j) } else { T::ZERO })
            .collect();
        let losses: Vec<T> = (0..count)
            .map(|j| {
                let (o, i) = (j / inner, j % inner);
                if coef[j] == T::ZERO {
                    T::ZERO
                } else {
                    -coef[j] * log_probs[(o * classes + targets[j]) * inner + i]
                }
            })
            .collect();
        let denom: T = coef.iter().copied().sum();
        let y = reduce(losses, &target_shape, opts.reduction, denom);
        if !needs_grad(&[self]) {
            return Ok(y);
        }
        let (targets, reduction) = (targets.to_vec(), opts.reduction);
        record(op, y, &[self], move |g, _| {
            // d loss_j / d x_k = coef_j * (softmax_k - [k == target_j]).
            let c: Vec<T> = (0..count)
                .map(|j| coef[j] * element_grad(&g, j, reduction, denom))
                .collect();
            let mut dx = log_probs;
            for o in 0..outer {
                for k in 0..classes {
                    let row = &mut dx[(o * classes + k) * inner..(o * classes + k + 1) * inner];
                    for (i, v) in row.iter_mut().enumerate() {
                        let j = o * inner + i;
                        let hot = if targets[j] == k { T::ONE } else { T::ZERO };
                        *v = if coef[j] == T::ZERO {
                            T::ZERO
                        } else {
                            c[j] * (v.exp() - hot)
                        };
                    }
                }
            }
            vec![Some(dx)]
        })
    }

    /// Binary cross-entropy of `self` (logits) against `target` probabilities of the same
    /// shape, as `F.binary_cross_entropy_with_logits`:
    /// `loss = -w * (p * y * log(sigmoid(x)) + (1 - y) * log(1 - sigmoid(x)))`, computed
    /// without overflow. Both the logits and the target receive gradients; `Mean` averages
    /// over all elements.
    pub fn bce_with_logits(&self, target: &Tensor<T>, opts: &BceOptions<T>) -> Result<Tensor<T>> {
        let op = "bce_with_logits";
        if self.shape() != target.shape() {
            return Err(Error::ShapeMismatch {
                op,
                lhs: self.shape().to_vec(),
                rhs: target.shape().to_vec(),
            });
        }
        let shape = self.shape().to_vec();
        let weight = constant_weights(op, opts.weight, &shape)?;
        let pos_weight = constant_weights(op, opts.pos_weight, &shape)?;
        let w = move |j: usize| weight.as_ref().map_or(T::ONE, |w| w[j]);
        let p = move |j: usize| pos_weight.as_ref().map_or(T::ONE, |p| p[j]);
        let (x, y) = (self.data(), target.data());
        // loss = w (p y softplus(-x) + (1 - y) softplus(x)): two non-negative terms, so no
        // cancellation (PyTorch's `(1 - y) x + lw softplus(-x)` loses the tail for x << 0).
        let losses: Vec<T> = (0..x.len())
            .map(|j| {
                let (sp, sp_neg) = softplus_pair(x[j]);
                w(j) * (p(j) * y[j] * sp_neg + (T::ONE - y[j]) * sp)
            })
            .collect();
        let denom = T::from_usize(x.len());
        let out = reduce(losses, &shape, opts.reduction, denom);
        if !needs_grad(&[self, target]) {
            return Ok(out);
        }
        let (xs, ys, reduction) = (
            self.data_arc().clone(),
            target.data_arc().clone(),
            opts.reduction,
        );
        record(op, out, &[self, target], move |g, needs| {
            let scale = |j: usize| w(j) * element_grad(&g, j, reduction, denom);
            let dx = needs[0].then(|| {
                (0..xs.len())
                    .map(|j| {
                        let (s, s_neg) = (sigmoid(xs[j]), sigmoid(-xs[j]));
                        scale(j) * ((T::ONE - ys[j]) * s - p(j) * ys[j] * s_neg)
                    })
                    .collect()
            });
            let dy = needs[1].then(|| {
                (0..xs.len())
                    .map(|j| {
                        let (sp, sp_neg) = softplus_pair(xs[j]);
                        scale(j) * (p(j) * sp_neg - sp)
                    })
                    .collect()
            });
            vec![dx, dy]
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn softplus_and_log1p_are_accurate_in_the_tails() {
        assert_eq!(softplus_pair(1000.0f64), (1000.0, 0.0));
        let (tail, big) = softplus_pair(-40.0f64);
        assert!((tail - (-40.0f64).exp()).abs() < 1e-30 && (big - 40.0).abs() < 1e-14);
        assert!((log1p(1e-20f64) - 1e-20).abs() < 1e-36);
        assert!((log1p(0.5f64) - 1.5f64.ln()).abs() < 1e-16);
    }

    #[test]
    fn reductions_and_the_empty_mean() {
        let l = vec![1.0f64, 2.0, 3.0];
        assert_eq!(
            reduce(l.clone(), &[3], Reduction::Sum, 3.0).item().unwrap(),
            6.0
        );
        assert_eq!(
            reduce(l.clone(), &[3], Reduction::Mean, 3.0)
                .item()
                .unwrap(),
            2.0
        );
        assert_eq!(reduce(l.clone(), &[3], Reduction::None, 3.0).shape(), &[3]);
        assert_eq!(
            reduce(vec![0.0f64; 3], &[3], Reduction::Mean, 0.0)
                .item()
                .unwrap(),
            0.0
        );
    }
}
