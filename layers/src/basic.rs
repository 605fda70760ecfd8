//! The reference's small conv units (docs/method.md §2.2 and 2.6):
//!
//! - `Basic2d`: conv k x k (stride 1) -> [BN] -> ReLU. With BN the conv has no bias; without,
//!   it has one. The ReLU is always there. Names: `conv.0` (the conv), `conv.bn`.
//! - `Basic2dTrans`: ConvTranspose2d(k 3, stride 2, pad 1, output_pad 1, no bias) -> BN -> ReLU,
//!   exactly doubling the size. Names: `conv`, `bn`.
//! - `Basic2dLocal`: the guide filter's spatially variant depthwise 3x3 conv with per-pixel
//!   filters -> BN -> ReLU. Its only entries are `bn`'s.

use autograd::{ConvTranspose2dParams, Float, Tape, Tensor};

use crate::batch_norm::{BatchNorm2d, BnConfig};
use crate::conv::{Conv2d, ConvTranspose2d};
use crate::init::Init;
use crate::module::{child, Entry, Forward, Module};
use crate::Result;

pub struct Basic2d<T: Float> {
    pub conv: Conv2d<T>,
    pub bn: Option<BatchNorm2d<T>>,
}

impl<T: Float> Basic2d<T> {
    /// `norm: None` gives a biased conv and no BN.
    pub fn new(
        input: usize,
        output: usize,
        norm: Option<BnConfig>,
        kernel: usize,
        padding: usize,
        init: &mut Init,
    ) -> Result<Self> {
        let conv = Conv2d::square(input, output, kernel, 1, padding, norm.is_none(), init)?;
        let bn = norm.map(|c| BatchNorm2d::new(output, c)).transpose()?;
        Ok(Basic2d { conv, bn })
    }

    /// The default 3x3, padding 1.
    pub fn k3(
        input: usize,
        output: usize,
        norm: Option<BnConfig>,
        init: &mut Init,
    ) -> Result<Self> {
        Self::new(input, output, norm, 3, 1, init)
    }
}

impl<T: Float> Module<T> for Basic2d<T> {
    fn visit<'a>(&'a self, prefix: &str, f: &mut dyn FnMut(&str, Entry<'a, T>)) {
        let seq = child(prefix, "conv");
        self.conv.visit(&child(&seq, "0"), f);
        if let Some(bn) = &self.bn {
            bn.visit(&child(&seq, "bn"), f);
        }
    }
}

impl<T: Float> Forward<T> for Basic2d<T> {
    fn forward(&self, tape: &Tape<T>, x: &Tensor<T>) -> Result<Tensor<T>> {
        let y = self.conv.forward(tape, x)?;
        let y = match &self.bn {
            Some(bn) => bn.forward(tape, &y)?,
            None => y,
        };
        Ok(y.relu()?)
    }
}

pub struct Basic2dTrans<T: Float> {
    pub conv: ConvTranspose2d<T>,
    pub bn: BatchNorm2d<T>,
}

impl<T: Float> Basic2dTrans<T> {
    pub fn new(input: usize, output: usize, bn: BnConfig, init: &mut Init) -> Result<Self> {
        let params = ConvTranspose2dParams {
            stride: (2, 2),
            padding: (1, 1),
            output_padding: (1, 1),
            ..ConvTranspose2dParams::default()
        };
        Ok(Basic2dTrans {
            conv: ConvTranspose2d::new(input, output, 3, params, false, init)?,
            bn: BatchNorm2d::new(output, bn)?,
        })
    }
}

impl<T: Float> Module<T> for Basic2dTrans<T> {
    fn visit<'a>(&'a self, prefix: &str, f: &mut dyn FnMut(&str, Entry<'a, T>)) {
        self.conv.visit(&child(prefix, "conv"), f);
        self.bn.visit(&child(prefix, "bn"), f);
    }
}

impl<T: Float> Forward<T> for Basic2dTrans<T> {
    fn forward(&self, tape: &Tape<T>, x: &Tensor<T>) -> Result<Tensor<T>> {
        let y = self.conv.forward(tape, x)?;
        Ok(self.bn.forward(tape, &y)?.relu()?)
    }
}

pub struct Basic2dLocal<T: Float> {
    pub bn: BatchNorm2d<T>,
}

impl<T: Float> Basic2dLocal<T> {
    pub fn new(channels: usize, bn: BnConfig) -> Result<Self> {
        Ok(Basic2dLocal {
            bn: BatchNorm2d::new(channels, bn)?,
        })
    }

    /// `relu(bn(local_conv2d(x, filters)))` for x (B,C,H,W) and filters (B, 9C, H, W), the 9
    /// taps of channel c at `9c + 3 (dy + 1) + (dx + 1)`.
    pub fn forward(&self, tape: &Tape<T>, x: &Tensor<T>, filters: &Tensor<T>) -> Result<Tensor<T>> {
        let y = x.local_conv2d(filters, 3, 1)?;
        Ok(self.bn.forward(tape, &y)?.relu()?)
    }
}

impl<T: Float> Module<T> for Basic2dLocal<T> {
    fn visit<'a>(&'a self, prefix: &str, f: &mut dyn FnMut(&str, Entry<'a, T>)) {
        self.bn.visit(&child(prefix, "bn"), f);
    }
}
