//! The extraction network (docs/method.md §2.3): a small ResNet-18-like
//! encoder-decoder on the RGB-D input, and the surface-normal head on its last feature.

use autograd::{Float, Tape, Tensor};
use layers::basic::{Basic2d, Basic2dTrans};
use layers::conv::Conv2d;
use layers::resnet::Layer;
use layers::{child, BnConfig, Entry, Forward, Init, Module};

use crate::model::crop_like;

/// The decoder features the fusion network filters, finest first, and the normals.
pub struct Extracted<T: Float> {
    /// dx1_1 .. dx1_4 at 1/2, 1/4, 1/8 and 1/16 of the input.
    pub decoder: [Tensor<T>; 4],
    /// x1_5, the deepest encoder feature (1/32).
    pub deepest: Tensor<T>,
    /// The unit surface normals (B, 3, 2 ceil(H/2), 2 ceil(W/2)), channels (row, col, depth).
    pub normals: Tensor<T>,
}

pub struct Extraction<T: Float> {
    layer1_0: Basic2d<T>,
    encoder: [Layer<T>; 5],
    dlayer1_4: Basic2dTrans<T>,
    dlayer1_3: Basic2dTrans<T>,
    dlayer1_2: Basic2dTrans<T>,
    dlayer1_1: Basic2dTrans<T>,
    dlayer1_0: Basic2dTrans<T>,
    layer2_0: Conv2d<T>,
}

impl<T: Float> Extraction<T> {
    /// Built in the reference's registration order, which is also the order of its random draws.
    pub fn new(bc: usize, bn: BnConfig, init: &mut Init) -> layers::Result<Self> {
        let c = [2 * bc, 4 * bc, 8 * bc, 16 * bc, 16 * bc, 16 * bc];
        let layer1_0 = Basic2d::new(4, c[0], Some(bn), 5, 2, init)?;
        let encoder = [
            Layer::new(c[0], c[1], 2, bn, init)?,
            Layer::new(c[1], c[2], 2, bn, init)?,
            Layer::new(c[2], c[3], 2, bn, init)?,
            Layer::new(c[3], c[4], 2, bn, init)?,
            Layer::new(c[4], c[5], 2, bn, init)?,
        ];
        Ok(Extraction {
            layer1_0,
            encoder,
            dlayer1_4: Basic2dTrans::new(c[5], c[4], bn, init)?,
            dlayer1_3: Basic2dTrans::new(2 * c[4], c[3], bn, init)?,
            dlayer1_2: Basic2dTrans::new(2 * c[3], c[2], bn, init)?,
            dlayer1_1: Basic2dTrans::new(2 * c[2], c[1], bn, init)?,
            dlayer1_0: Basic2dTrans::new(2 * c[1], c[1], bn, init)?,
            layer2_0: Conv2d::square(c[1], 3, 3, 1, 1, true, init)?,
        })
    }

    pub fn forward(&self, tape: &Tape<T>, rgbd: &Tensor<T>) -> layers::Result<Extracted<T>> {
        let mut x = vec![self.layer1_0.forward(tape, rgbd)?];
        for layer in &self.encoder {
            let next = layer.forward(tape, x.last().expect("non-empty"))?;
            x.push(next);
        }
        let up = |m: &Basic2dTrans<T>, below: &Tensor<T>, skip: &Tensor<T>| -> layers::Result<_> {
            Ok(crop_like(&m.forward(tape, below)?, skip)?)
        };
        let cat = |a: &Tensor<T>, b: &Tensor<T>| Tensor::concat(&[a, b], 1);
        let dx1_4 = up(&self.dlayer1_4, &x[5], &x[4])?;
        let dx1_3 = up(&self.dlayer1_3, &cat(&dx1_4, &x[4])?, &x[3])?;
        let dx1_2 = up(&self.dlayer1_2, &cat(&dx1_3, &x[3])?, &x[2])?;
        let dx1_1 = up(&self.dlayer1_1, &cat(&dx1_2, &x[2])?, &x[1])?;
        let dx1_0 = self.dlayer1_0.forward(tape, &cat(&dx1_1, &x[1])?)?;
        let raw = self.layer2_0.forward(tape, &dx1_0)?;
        Ok(Extracted {
            decoder: [dx1_1, dx1_2, dx1_3, dx1_4],
            deepest: x.pop().expect("six stages"),
            normals: normalise_normals(&raw)?,
        })
    }
}

/// The reference's normalisation: divide each pixel's vector by its length, except where the
/// squared length is below 1e-2, which is left as it is (its divisor is set to 1).
fn normalise_normals<T: Float>(raw: &Tensor<T>) -> autograd::Result<Tensor<T>> {
    let s = raw.mul(raw)?.sum_axes(&[1], true)?;
    let small: Vec<T> = s
        .data()
        .iter()
        .map(|v| if v.to_f64() < 1e-2 { T::ONE } else { T::ZERO })
        .collect();
    let small = Tensor::from_vec(small, s.shape())?;
    // s' = s where s >= 1e-2, else 1; a constant mask keeps the gradient exact on both sides.
    let s = s.mul(&small.rsub_scalar(1.0)?)?.add(&small)?;
    raw.div(&s.sqrt()?)
}

impl<T: Float> Module<T> for Extraction<T> {
    fn visit<'a>(&'a self, prefix: &str, f: &mut dyn FnMut(&str, Entry<'a, T>)) {
        self.layer1_0.visit(&child(prefix, "layer1_0"), f);
        for (i, layer) in self.encoder.iter().enumerate() {
            layer.visit(&child(prefix, &format!("layer1_{}", i + 1)), f);
        }
        self.dlayer1_4.visit(&child(prefix, "dlayer1_4"), f);
        self.dlayer1_3.visit(&child(prefix, "dlayer1_3"), f);
        self.dlayer1_2.visit(&child(prefix, "dlayer1_2"), f);
        self.dlayer1_1.visit(&child(prefix, "dlayer1_1"), f);
        self.dlayer1_0.visit(&child(prefix, "dlayer1_0"), f);
        self.layer2_0.visit(&child(prefix, "layer2_0"), f);
    }
}
