//! The fusion network (docs/method.md §2.5): a second ResNet encoder on the
//! predicted normals; after each of its first four stages a fusion layer (a guide filter layer
//! in GFL4) filters the extraction decoder feature of the same size, guided by the stage's
//! output, and its result feeds the next stage. A short decoder brings the deepest features of
//! both branches back to 1/8 of the input.

use autograd::{Float, Tape, Tensor};
use layers::basic::Basic2dTrans;
use layers::fusion::Fusion;
use layers::resnet::Layer;
use layers::{child, BnConfig, Entry, Forward, Init, Module};

use crate::model::crop_like;
use crate::model::fusion_kind::FusionKind;

pub struct FusionOutput<T: Float> {
    /// dc4_3 (B, 16 bc, 2 ceil(H/16), 2 ceil(W/16)): the input of the random walk.
    pub feature: Tensor<T>,
    /// The confidence map of each fusion layer (B, 2, h, w), where it has one.
    pub confidences: Vec<Option<Tensor<T>>>,
}

pub struct FusionNet<T: Float> {
    guides: Vec<Box<dyn Fusion<T>>>,
    encoder: [Layer<T>; 5],
    dlayer4_4: Basic2dTrans<T>,
    dlayer4_3: Basic2dTrans<T>,
}

impl<T: Float> FusionNet<T> {
    /// The guides are created before the encoder, as in the reference (state_dict and RNG order).
    pub fn new(bc: usize, kind: FusionKind, bn: BnConfig, init: &mut Init) -> layers::Result<Self> {
        let c = [4 * bc, 8 * bc, 16 * bc, 16 * bc, 16 * bc];
        let guides = c[..4]
            .iter()
            .map(|&ch| kind.build(ch, bn, init))
            .collect::<layers::Result<Vec<_>>>()?;
        let encoder = [
            Layer::new(3, c[0], 2, bn, init)?,
            Layer::new(c[0], c[1], 2, bn, init)?,
            Layer::new(c[1], c[2], 2, bn, init)?,
            Layer::new(c[2], c[3], 2, bn, init)?,
            Layer::new(c[3], c[4], 2, bn, init)?,
        ];
        Ok(FusionNet {
            guides,
            encoder,
            dlayer4_4: Basic2dTrans::new(2 * c[4], c[3], bn, init)?,
            dlayer4_3: Basic2dTrans::new(2 * c[3], c[2], bn, init)?,
        })
    }

    /// `decoder` = [dx1_1, dx1_2, dx1_3, dx1_4] of the extraction network, `deepest` = x1_5.
    pub fn forward(
        &self,
        tape: &Tape<T>,
        normals: &Tensor<T>,
        decoder: &[Tensor<T>; 4],
        deepest: &Tensor<T>,
    ) -> layers::Result<FusionOutput<T>> {
        let mut x = normals.clone();
        let mut confidences = Vec::with_capacity(4);
        for (k, (guide, stage)) in self.guides.iter().zip(&self.encoder).enumerate() {
            let guidance = stage.forward(tape, &x)?;
            let fused = guide.fuse(tape, &decoder[k], &guidance)?;
            confidences.push(fused.confidence);
            x = fused.output;
        }
        let g4 = x.clone();
        let x3_5 = self.encoder[4].forward(tape, &x)?;
        let x4_5 = Tensor::concat(&[deepest, &x3_5], 1)?;
        let dx4_4 = crop_like(&self.dlayer4_4.forward(tape, &x4_5)?, &g4)?;
        let feature = self
            .dlayer4_3
            .forward(tape, &Tensor::concat(&[&dx4_4, &g4], 1)?)?;
        Ok(FusionOutput {
            feature,
            confidences,
        })
    }
}

impl<T: Float> Module<T> for FusionNet<T> {
    fn visit<'a>(&'a self, prefix: &str, f: &mut dyn FnMut(&str, Entry<'a, T>)) {
        for (i, g) in self.guides.iter().enumerate() {
            g.visit(&child(prefix, &format!("guide{}", i + 1)), f);
        }
        for (i, layer) in self.encoder.iter().enumerate() {
            layer.visit(&child(prefix, &format!("layer3_{}", i + 1)), f);
        }
        self.dlayer4_4.visit(&child(prefix, "dlayer4_4"), f);
        self.dlayer4_3.visit(&child(prefix, "dlayer4_3"), f);
    }
}
