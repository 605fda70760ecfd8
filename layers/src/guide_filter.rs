//! The guide filter layer (GFL, docs/method.md §2.6), for X (the extraction
//! feature that is filtered) and G (the guidance), both (B, C, H, W):
//!
//! 1. confidence M = softmax_c(ReLU(conv00(cat[X, G])))            (B, 2, H, W)
//! 2. X' = X * M[:,0], G' = G * M[:,1], Z = cat[X', G']
//! 3. K'  = conv12(ReLU(conv11(Z)))                                  (B, 9C, H, W), no norm
//! 4. K'' = conv22(avgpool(ReLU(conv21(Z)))), as (B, C, C), [o, i] = flat[o C + i]
//! 5. Y1 = ReLU(BN(local_conv(X', K')))                              (`local`)
//! 6. Y2 = ReLU(BN(K'' @ Y1))                                        (`br`)
//! 7. out = conv3(Y2), a 3x3 conv-BN-ReLU
//!
//! Without confidence (GUIDE4) steps 1-2 are skipped: Z = cat[X, G] and the filters apply to X.
//! Entry order (and so init order) is the reference's: local, conv11, conv12, conv21, conv22,
//! br, conv3, conv00.

use autograd::{Float, Tape, Tensor};

use crate::basic::{Basic2d, Basic2dLocal};
use crate::batch_norm::{BatchNorm2d, BnConfig};
use crate::conv::Conv2d;
use crate::fusion::{check_pair, Fused, Fusion};
use crate::init::Init;
use crate::module::{child, require, Entry, Forward, Module};
use crate::Result;

pub struct GuideFilterLayer<T: Float> {
    pub channels: usize,
    pub local: Basic2dLocal<T>,
    pub conv11: Basic2d<T>,
    pub conv12: Conv2d<T>,
    pub conv21: Basic2d<T>,
    pub conv22: Conv2d<T>,
    /// `br.0`, followed by a ReLU.
    pub br: BatchNorm2d<T>,
    pub conv3: Basic2d<T>,
    /// The confidence unit, absent in the GUIDE4 ablation.
    pub conv00: Option<Basic2d<T>>,
}

impl<T: Float> GuideFilterLayer<T> {
    pub fn new(channels: usize, confidence: bool, bn: BnConfig, init: &mut Init) -> Result<Self> {
        require(
            "GuideFilterLayer",
            channels > 0,
            "channel count must be positive",
        )?;
        let c = channels;
        let local = Basic2dLocal::new(c, bn)?;
        let conv11 = Basic2d::k3(2 * c, c, None, init)?;
        let conv12 = Conv2d::square(c, 9 * c, 1, 1, 0, true, init)?;
        let conv21 = Basic2d::k3(2 * c, c, None, init)?;
        let conv22 = Conv2d::square(c, c * c, 1, 1, 0, true, init)?;
        let br = BatchNorm2d::new(c, bn)?;
        let conv3 = Basic2d::k3(c, c, Some(bn), init)?;
        let conv00 = confidence
            .then(|| Basic2d::k3(2 * c, 2, None, init))
            .transpose()?;
        Ok(GuideFilterLayer {
            channels,
            local,
            conv11,
            conv12,
            conv21,
            conv22,
            br,
            conv3,
            conv00,
        })
    }
}

impl<T: Float> Module<T> for GuideFilterLayer<T> {
    fn visit<'a>(&'a self, prefix: &str, f: &mut dyn FnMut(&str, Entry<'a, T>)) {
        self.local.visit(&child(prefix, "local"), f);
        self.conv11.visit(&child(prefix, "conv11"), f);
        self.conv12.visit(&child(prefix, "conv12"), f);
        self.conv21.visit(&child(prefix, "conv21"), f);
        self.conv22.visit(&child(prefix, "conv22"), f);
        self.br.visit(&child(&child(prefix, "br"), "0"), f);
        self.conv3.visit(&child(prefix, "conv3"), f);
        if let Some(c) = &self.conv00 {
            c.visit(&child(prefix, "conv00"), f);
        }
    }
}

impl<T: Float> Fusion<T> for GuideFilterLayer<T> {
    fn fuse(&self, tape: &Tape<T>, x: &Tensor<T>, g: &Tensor<T>) -> Result<Fused<T>> {
        check_pair("GuideFilterLayer", x, g, self.channels)?;
        let (b, c) = (x.shape()[0], self.channels);
        let (x, g, confidence) = match &self.conv00 {
            Some(conv00) => {
                let m = conv00
                    .forward(tape, &Tensor::concat(&[x, g], 1)?)?
                    .softmax(1)?;
                let xw = x.mul(&m.narrow(1, 0, 1)?)?;
                let gw = g.mul(&m.narrow(1, 1, 1)?)?;
                (xw, gw, Some(m))
            }
            None => (x.clone(), g.clone(), None),
        };
        let z = Tensor::concat(&[&x, &g], 1)?;
        let spatial = self.conv12.forward(tape, &self.conv11.forward(tape, &z)?)?;
        let pooled = self.conv21.forward(tape, &z)?.global_avg_pool2d()?;
        let mix = self.conv22.forward(tape, &pooled)?.reshape(&[b, c, c])?;
        let y = self.local.forward(tape, &x, &spatial)?;
        let y = self.br.forward(tape, &y.channel_mix(&mix)?)?.relu()?;
        Ok(Fused {
            output: self.conv3.forward(tape, &y)?,
            confidence,
        })
    }
}
