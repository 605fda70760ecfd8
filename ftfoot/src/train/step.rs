//! The losses of one training step (docs/method.md §3): a forward on the
//! batch, a second forward without gradients on a transformed copy (in train mode, so batch
//! norm uses and updates batch statistics as the reference does), and the four terms.

use autograd::{Float, Tape, Tensor};

use crate::loss::{
    consistency, entropy, footprint_cross_entropy, surface_normal_rmse, LossWeights,
};
use crate::model::{crop_like, FtFoot, Output};
use crate::train::selfsup::Transform;

/// The four loss terms, each still on the tape so its own gradient can be taken.
pub struct LossTerms<T: Float> {
    pub ss: Tensor<T>,
    pub se: Tensor<T>,
    pub ce: Tensor<T>,
    pub sn: Tensor<T>,
}

/// The plain values of one step's losses.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct LossValues {
    pub ss: f64,
    pub se: f64,
    pub ce: f64,
    pub sn: f64,
    pub total: f64,
}

/// Loss values summed over steps or frames, for their means.
#[derive(Clone, Copy, Debug, Default)]
pub struct LossSums {
    pub sum: LossValues,
    pub count: usize,
}

impl LossSums {
    pub fn add(&mut self, v: &LossValues) {
        let s = &mut self.sum;
        for (acc, v) in [
            (&mut s.ss, v.ss),
            (&mut s.se, v.se),
            (&mut s.ce, v.ce),
            (&mut s.sn, v.sn),
            (&mut s.total, v.total),
        ] {
            *acc += v;
        }
        self.count += 1;
    }

    /// The mean of every term (all 0 when nothing was added).
    pub fn mean(&self) -> LossValues {
        let n = self.count.max(1) as f64;
        let s = &self.sum;
        LossValues {
            ss: s.ss / n,
            se: s.se / n,
            ce: s.ce / n,
            sn: s.sn / n,
            total: s.total / n,
        }
    }
}

impl<T: Float> LossTerms<T> {
    /// `ss * L_ss + se * L_se + ce * L_ce + sn * L_sn`.
    pub fn total(&self, w: &LossWeights) -> autograd::Result<Tensor<T>> {
        self.ss
            .mul_scalar(w.ss)?
            .add(&self.se.mul_scalar(w.se)?)?
            .add(&self.ce.mul_scalar(w.ce)?)?
            .add(&self.sn.mul_scalar(w.sn)?)
    }

    pub fn values(&self, w: &LossWeights) -> autograd::Result<LossValues> {
        let (ss, se, ce, sn) = (
            self.ss.item()?.to_f64(),
            self.se.item()?.to_f64(),
            self.ce.item()?.to_f64(),
            self.sn.item()?.to_f64(),
        );
        Ok(LossValues {
            ss,
            se,
            ce,
            sn,
            total: w.ss * ss + w.se * se + w.ce * ce + w.sn * sn,
        })
    }

    /// The name of the first term that is not finite, if any.
    pub fn first_non_finite(&self) -> Option<&'static str> {
        [
            ("L_ss", &self.ss),
            ("L_se", &self.se),
            ("L_ce", &self.ce),
            ("L_sn", &self.sn),
        ]
        .into_iter()
        .find(|(_, t)| t.data().iter().any(|v| !v.is_finite()))
        .map(|(name, _)| name)
    }
}

/// The inputs and targets of a step, in the model's float type.
pub struct StepInput<'a, T: Float> {
    /// (B, 4, H, W)
    pub rgbd: &'a Tensor<T>,
    /// (B, 3, H, W), -1 = no ground truth
    pub normals: &'a Tensor<T>,
    /// (B, H, W) in {0, 1}: the L_ce target, the footprint (or, with `data.supervision =
    /// "ground_truth"`, the freespace ground truth; `train::batch`).
    pub footprint: &'a Tensor<T>,
    /// (B, H, W) per-pixel entropy weights (superpixel boundaries), or uniform.
    pub entropy_weight: Option<&'a Tensor<T>>,
    /// Weight of L_ce's pixels off the footprint (`LossWeights::ce_negative`).
    pub ce_negative: f64,
}

/// Both forwards and the four terms; returns the first forward's outputs too.
pub fn step_losses<T: Float>(
    model: &FtFoot<T>,
    tape: &Tape<T>,
    input: &StepInput<'_, T>,
    transform: Transform,
) -> layers::Result<(LossTerms<T>, Output<T>)> {
    let out = model.forward(tape, input.rgbd)?;
    let feat_ss = {
        let _no_grad = tape.no_grad();
        let shifted = transform.apply_to_input(input.rgbd)?;
        model.forward(tape, &shifted)?.feat
    };
    let (pred, target) = transform.align(&out.feat, &feat_ss)?;
    let (h, w) = (input.rgbd.shape()[2], input.rgbd.shape()[3]);
    let pred_up = out.trav.resize_bilinear((h, w), true)?;
    let sn = crop_like(&out.sn, input.rgbd)?;
    let terms = LossTerms {
        ss: consistency(&pred, &target)?,
        se: entropy(&pred_up, input.entropy_weight)?,
        ce: footprint_cross_entropy(&pred_up, input.footprint, input.ce_negative)?,
        sn: surface_normal_rmse(&sn, input.normals)?,
    };
    Ok((terms, out))
}
