//! The STANDARD4 ablation (docs/method.md §2.11): the guide filter layer's slot
//! filled with plain convolutions, cat[X, G] -> 3 x Basic2d(2C->2C, 3x3, BN) ->
//! Basic2d(2C->2C, 1x1, BN) -> Basic2d(2C->C, 3x3, BN). Names conv1 .. conv5.

use autograd::{Float, Tape, Tensor};

use crate::basic::Basic2d;
use crate::batch_norm::BnConfig;
use crate::fusion::{check_pair, Fused, Fusion};
use crate::init::Init;
use crate::module::{child, require, Entry, Forward, Module};
use crate::Result;

pub struct StandardFusion<T: Float> {
    pub channels: usize,
    pub convs: [Basic2d<T>; 5],
}

impl<T: Float> StandardFusion<T> {
    pub fn new(channels: usize, bn: BnConfig, init: &mut Init) -> Result<Self> {
        require(
            "StandardFusion",
            channels > 0,
            "channel count must be positive",
        )?;
        let c2 = 2 * channels;
        let n = Some(bn);
        Ok(StandardFusion {
            channels,
            convs: [
                Basic2d::k3(c2, c2, n, init)?,
                Basic2d::k3(c2, c2, n, init)?,
                Basic2d::k3(c2, c2, n, init)?,
                Basic2d::new(c2, c2, n, 1, 0, init)?,
                Basic2d::k3(c2, channels, n, init)?,
            ],
        })
    }
}

impl<T: Float> Module<T> for StandardFusion<T> {
    fn visit<'a>(&'a self, prefix: &str, f: &mut dyn FnMut(&str, Entry<'a, T>)) {
        for (i, c) in self.convs.iter().enumerate() {
            c.visit(&child(prefix, &format!("conv{}", i + 1)), f);
        }
    }
}

impl<T: Float> Fusion<T> for StandardFusion<T> {
    fn fuse(&self, tape: &Tape<T>, x: &Tensor<T>, g: &Tensor<T>) -> Result<Fused<T>> {
        check_pair("StandardFusion", x, g, self.channels)?;
        let mut y = Tensor::concat(&[x, g], 1)?;
        for c in &self.convs {
            y = c.forward(tape, &y)?;
        }
        Ok(Fused {
            output: y,
            confidence: None,
        })
    }
}
