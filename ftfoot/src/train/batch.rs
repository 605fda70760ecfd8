//! Samples from the data side, stacked into the tensors the model and the losses eat.

use autograd::{Result, Tensor};

use crate::data::Sample;

/// One batch: inputs and targets as (B, ...) tensors.
pub struct Batch {
    /// (B, 4, H, W) RGB-D.
    pub rgbd: Tensor<f32>,
    /// (B, 3, H, W) ground-truth normals, -1 where invalid.
    pub normals: Tensor<f32>,
    /// (B, H, W) footprint labels in {0, 1} (all 0 for frames without poses).
    pub footprint: Tensor<f32>,
    pub names: Vec<String>,
}

impl Batch {
    pub fn stack(samples: &[Sample]) -> Result<Batch> {
        let first = samples
            .first()
            .ok_or_else(|| autograd::Error::InvalidArgument {
                op: "Batch::stack",
                message: "an empty batch".into(),
            })?;
        let (h, w) = (first.height, first.width);
        let mut rgbd = Vec::with_capacity(samples.len() * 4 * h * w);
        let mut normals = Vec::with_capacity(samples.len() * 3 * h * w);
        let mut footprint = Vec::with_capacity(samples.len() * h * w);
        for s in samples {
            if (s.height, s.width) != (h, w) {
                return Err(autograd::Error::ShapeMismatch {
                    op: "Batch::stack",
                    lhs: vec![h, w],
                    rhs: vec![s.height, s.width],
                });
            }
            rgbd.extend_from_slice(&s.rgbd);
            normals.extend_from_slice(&s.normals);
            match &s.footprint {
                Some(f) => footprint.extend(f.iter().map(|&v| (v > 0) as u8 as f32)),
                None => footprint.extend(std::iter::repeat_n(0.0, h * w)),
            }
        }
        let b = samples.len();
        Ok(Batch {
            rgbd: Tensor::from_vec(rgbd, &[b, 4, h, w])?,
            normals: Tensor::from_vec(normals, &[b, 3, h, w])?,
            footprint: Tensor::from_vec(footprint, &[b, h, w])?,
            names: samples.iter().map(|s| s.name.clone()).collect(),
        })
    }
}
