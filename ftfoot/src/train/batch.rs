//! Samples from the data side, stacked into the tensors the model and the losses eat.

use autograd::Tensor;

use crate::data::{Mask, Sample, Supervision};
use crate::error::{Error, Result};

/// One batch: inputs and targets as (B, ...) tensors.
pub struct Batch {
    /// (B, 4, H, W) RGB-D.
    pub rgbd: Tensor<f32>,
    /// (B, 3, H, W) ground-truth normals, -1 where invalid.
    pub normals: Tensor<f32>,
    /// (B, H, W) the L_ce target in {0, 1}: the footprint (all 0 for frames without poses),
    /// or with [`Supervision::GroundTruth`] the freespace ground truth.
    pub ce_target: Tensor<f32>,
    pub names: Vec<String>,
}

impl Batch {
    /// The batch with the footprint as the L_ce target (validation always uses it).
    pub fn stack(samples: &[Sample]) -> Result<Batch> {
        Batch::stack_for(samples, Supervision::Footprint)
    }

    /// The batch with the L_ce target `supervision` selects; with the ground truth, a sample
    /// that has none is an error naming it.
    pub fn stack_for(samples: &[Sample], supervision: Supervision) -> Result<Batch> {
        let first = samples
            .first()
            .ok_or_else(|| autograd::Error::InvalidArgument {
                op: "Batch::stack",
                message: "an empty batch".into(),
            })?;
        let (h, w) = (first.height, first.width);
        let mut rgbd = Vec::with_capacity(samples.len() * 4 * h * w);
        let mut normals = Vec::with_capacity(samples.len() * 3 * h * w);
        let mut target = Vec::with_capacity(samples.len() * h * w);
        for s in samples {
            if (s.height, s.width) != (h, w) {
                return Err(autograd::Error::ShapeMismatch {
                    op: "Batch::stack",
                    lhs: vec![h, w],
                    rhs: vec![s.height, s.width],
                }
                .into());
            }
            rgbd.extend_from_slice(&s.rgbd);
            normals.extend_from_slice(&s.normals);
            match (supervision, &s.footprint) {
                (Supervision::Footprint, Some(f)) => {
                    target.extend(f.iter().map(|&v| (v > 0) as u8 as f32))
                }
                (Supervision::Footprint, None) => target.extend(std::iter::repeat_n(0.0, h * w)),
                (Supervision::GroundTruth, _) => {
                    let truth = s.freespace.as_ref().ok_or_else(|| {
                        Error::Config(format!(
                            "data.supervision = \"ground_truth\": frame {} has no freespace \
                             ground truth",
                            s.name
                        ))
                    })?;
                    target.extend(nearest_plane(truth, h, w));
                }
            }
        }
        let b = samples.len();
        Ok(Batch {
            rgbd: Tensor::from_vec(rgbd, &[b, 4, h, w])?,
            normals: Tensor::from_vec(normals, &[b, 3, h, w])?,
            ce_target: Tensor::from_vec(target, &[b, h, w])?,
            names: samples.iter().map(|s| s.name.clone()).collect(),
        })
    }
}

/// `mask` (the ground truth at the camera's resolution, flipped with its sample) brought to
/// the sample's `h x w` by nearest neighbour, as 0/1 values. ORFD samples are the whole frame
/// resized (no crop), so pixel centres map straight across.
fn nearest_plane(mask: &Mask, h: usize, w: usize) -> impl Iterator<Item = f32> + '_ {
    (0..h).flat_map(move |r| {
        let sr = ((2 * r + 1) * mask.height / (2 * h)).min(mask.height.saturating_sub(1));
        (0..w).map(move |c| {
            let sc = ((2 * c + 1) * mask.width / (2 * w)).min(mask.width.saturating_sub(1));
            f32::from(u8::from(mask.data[sr * mask.width + sc] > 0))
        })
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> Sample {
        let (h, w) = (2, 3);
        Sample {
            name: "f".into(),
            height: h,
            width: w,
            rgbd: vec![0.0; 4 * h * w],
            normals: vec![-1.0; 3 * h * w],
            normal_valid: vec![0; h * w],
            footprint: Some(vec![0, 0, 0, 0, 1, 0]),
            // Twice the sample's size: the left two thirds of the bottom half traversable.
            freespace: Some(Mask {
                height: 4,
                width: 6,
                data: [[0; 6], [0; 6], [1, 1, 1, 1, 0, 0], [1, 1, 1, 1, 0, 0]].concat(),
            }),
            ground_region: None,
            flipped: false,
        }
    }

    #[test]
    fn ground_truth_supervision_replaces_the_footprint_as_the_ce_target() {
        let s = sample();
        let foot = Batch::stack(std::slice::from_ref(&s)).unwrap();
        assert_eq!(foot.ce_target.data(), &[0.0, 0.0, 0.0, 0.0, 1.0, 0.0]);
        let truth = Batch::stack_for(std::slice::from_ref(&s), Supervision::GroundTruth).unwrap();
        assert_eq!(truth.ce_target.data(), &[0.0, 0.0, 0.0, 1.0, 1.0, 0.0]);
        assert_eq!(truth.rgbd.data(), foot.rgbd.data());
        let mut bare = s;
        bare.freespace = None;
        let e = Batch::stack_for(&[bare], Supervision::GroundTruth)
            .err()
            .unwrap();
        assert!(e.to_string().contains("frame f has no freespace"), "{e}");
    }
}
