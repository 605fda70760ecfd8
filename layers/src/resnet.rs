//! ResNet-18 building blocks as the reference uses them (docs/method.md §2.2).
//!
//! BasicBlock: conv3x3(stride) -> BN -> ReLU -> conv3x3 -> BN, plus the identity (through a
//! strided conv1x1 -> BN projection when the stride or channel count changes), then ReLU unless
//! `act` is off. A `Layer` is two blocks, the first carrying the stride and the projection.

use autograd::{Float, Tape, Tensor};

use crate::batch_norm::{BatchNorm2d, BnConfig};
use crate::conv::Conv2d;
use crate::init::Init;
use crate::module::{child, Entry, Forward, Module};
use crate::Result;

pub struct BasicBlock<T: Float> {
    pub conv1: Conv2d<T>,
    pub bn1: BatchNorm2d<T>,
    pub conv2: Conv2d<T>,
    pub bn2: BatchNorm2d<T>,
    /// `downsample.0` (conv1x1 with the stride) and `downsample.1` (BN).
    pub downsample: Option<(Conv2d<T>, BatchNorm2d<T>)>,
    /// Whether the final ReLU is applied.
    pub act: bool,
}

impl<T: Float> BasicBlock<T> {
    pub fn new(
        input: usize,
        output: usize,
        stride: usize,
        act: bool,
        bn: BnConfig,
        init: &mut Init,
    ) -> Result<Self> {
        let conv1 = Conv2d::square(input, output, 3, stride, 1, false, init)?;
        let bn1 = BatchNorm2d::new(output, bn)?;
        let conv2 = Conv2d::square(output, output, 3, 1, 1, false, init)?;
        let bn2 = BatchNorm2d::new(output, bn)?;
        let downsample = if stride != 1 || input != output {
            Some((
                Conv2d::square(input, output, 1, stride, 0, false, init)?,
                BatchNorm2d::new(output, bn)?,
            ))
        } else {
            None
        };
        Ok(BasicBlock {
            conv1,
            bn1,
            conv2,
            bn2,
            downsample,
            act,
        })
    }
}

impl<T: Float> Module<T> for BasicBlock<T> {
    fn visit<'a>(&'a self, prefix: &str, f: &mut dyn FnMut(&str, Entry<'a, T>)) {
        self.conv1.visit(&child(prefix, "conv1"), f);
        self.bn1.visit(&child(prefix, "bn1"), f);
        self.conv2.visit(&child(prefix, "conv2"), f);
        self.bn2.visit(&child(prefix, "bn2"), f);
        if let Some((conv, bn)) = &self.downsample {
            let d = child(prefix, "downsample");
            conv.visit(&child(&d, "0"), f);
            bn.visit(&child(&d, "1"), f);
        }
    }
}

impl<T: Float> Forward<T> for BasicBlock<T> {
    fn forward(&self, tape: &Tape<T>, x: &Tensor<T>) -> Result<Tensor<T>> {
        let y = self
            .bn1
            .forward(tape, &self.conv1.forward(tape, x)?)?
            .relu()?;
        let y = self.bn2.forward(tape, &self.conv2.forward(tape, &y)?)?;
        let identity = match &self.downsample {
            Some((conv, bn)) => bn.forward(tape, &conv.forward(tape, x)?)?,
            None => x.clone(),
        };
        let y = y.add(&identity)?;
        Ok(if self.act { y.relu()? } else { y })
    }
}

/// Two BasicBlocks (`_make_layer` with 2 blocks), named "0" and "1".
pub struct Layer<T: Float> {
    pub blocks: [BasicBlock<T>; 2],
}

impl<T: Float> Layer<T> {
    pub fn new(
        input: usize,
        output: usize,
        stride: usize,
        bn: BnConfig,
        init: &mut Init,
    ) -> Result<Self> {
        let first = BasicBlock::new(input, output, stride, true, bn, init)?;
        let second = BasicBlock::new(output, output, 1, true, bn, init)?;
        Ok(Layer {
            blocks: [first, second],
        })
    }
}

impl<T: Float> Module<T> for Layer<T> {
    fn visit<'a>(&'a self, prefix: &str, f: &mut dyn FnMut(&str, Entry<'a, T>)) {
        for (i, b) in self.blocks.iter().enumerate() {
            b.visit(&child(prefix, &i.to_string()), f);
        }
    }
}

impl<T: Float> Forward<T> for Layer<T> {
    fn forward(&self, tape: &Tape<T>, x: &Tensor<T>) -> Result<Tensor<T>> {
        let y = self.blocks[0].forward(tape, x)?;
        self.blocks[1].forward(tape, &y)
    }
}
