//! Convolution layers: `Conv2d` with the reference's truncated-normal init, and
//! `ConvTranspose2d` with PyTorch's default init. Weights are stored as PyTorch stores them:
//! (out, in/groups, kh, kw) for Conv2d, (in, out/groups, kh, kw) for ConvTranspose2d.

use autograd::{Conv2dParams, ConvTranspose2dParams, Float, Tape, Tensor};

use crate::init::Init;
use crate::module::{child, require, Entry, Forward, Module, Param};
use crate::Result;

pub struct Conv2d<T: Float> {
    pub weight: Param<T>,
    pub bias: Option<Param<T>>,
    pub params: Conv2dParams,
}

impl<T: Float> Conv2d<T> {
    /// A square `kernel` x `kernel` convolution; bias (if any) starts at 0.
    pub fn new(
        input: usize,
        output: usize,
        kernel: usize,
        params: Conv2dParams,
        bias: bool,
        init: &mut Init,
    ) -> Result<Self> {
        require(
            "Conv2d",
            input > 0 && output > 0 && kernel > 0 && params.groups > 0,
            format!(
                "channels {input}->{output}, kernel {kernel}, groups {} must be positive",
                params.groups
            ),
        )?;
        require(
            "Conv2d",
            input.is_multiple_of(params.groups) && output.is_multiple_of(params.groups),
            format!(
                "channels {input}->{output} not divisible by groups {}",
                params.groups
            ),
        )?;
        let weight = Param::new(init.conv_weight(&[output, input / params.groups, kernel, kernel]));
        let bias = bias.then(|| Param::new(Tensor::zeros(&[output])));
        Ok(Conv2d {
            weight,
            bias,
            params,
        })
    }

    /// `kernel` x `kernel`, stride `stride`, padding `padding` on both axes, no dilation or groups.
    pub fn square(
        input: usize,
        output: usize,
        kernel: usize,
        stride: usize,
        padding: usize,
        bias: bool,
        init: &mut Init,
    ) -> Result<Self> {
        let params = Conv2dParams {
            stride: (stride, stride),
            padding: (padding, padding),
            ..Conv2dParams::default()
        };
        Self::new(input, output, kernel, params, bias, init)
    }
}

impl<T: Float> Module<T> for Conv2d<T> {
    fn visit<'a>(&'a self, prefix: &str, f: &mut dyn FnMut(&str, Entry<'a, T>)) {
        f(&child(prefix, "weight"), Entry::Param(&self.weight));
        if let Some(b) = &self.bias {
            f(&child(prefix, "bias"), Entry::Param(b));
        }
    }
}

impl<T: Float> Forward<T> for Conv2d<T> {
    fn forward(&self, tape: &Tape<T>, x: &Tensor<T>) -> Result<Tensor<T>> {
        let b = self.bias.as_ref().map(|b| b.on(tape));
        Ok(x.conv2d(&self.weight.on(tape), b.as_ref(), self.params)?)
    }
}

pub struct ConvTranspose2d<T: Float> {
    pub weight: Param<T>,
    pub bias: Option<Param<T>>,
    pub params: ConvTranspose2dParams,
}

impl<T: Float> ConvTranspose2d<T> {
    /// PyTorch's default init: weight and bias U(+-1/sqrt(out/groups * k * k)).
    pub fn new(
        input: usize,
        output: usize,
        kernel: usize,
        params: ConvTranspose2dParams,
        bias: bool,
        init: &mut Init,
    ) -> Result<Self> {
        require(
            "ConvTranspose2d",
            input > 0 && output > 0 && kernel > 0 && params.groups > 0,
            format!(
                "channels {input}->{output}, kernel {kernel}, groups {} must be positive",
                params.groups
            ),
        )?;
        require(
            "ConvTranspose2d",
            input.is_multiple_of(params.groups) && output.is_multiple_of(params.groups),
            format!(
                "channels {input}->{output} not divisible by groups {}",
                params.groups
            ),
        )?;
        let shape = [input, output / params.groups, kernel, kernel];
        let weight = Param::new(init.kaiming_uniform(&shape));
        let bias = bias.then(|| Param::new(init.default_bias(output, Init::fan_in(&shape))));
        Ok(ConvTranspose2d {
            weight,
            bias,
            params,
        })
    }
}

impl<T: Float> Module<T> for ConvTranspose2d<T> {
    fn visit<'a>(&'a self, prefix: &str, f: &mut dyn FnMut(&str, Entry<'a, T>)) {
        f(&child(prefix, "weight"), Entry::Param(&self.weight));
        if let Some(b) = &self.bias {
            f(&child(prefix, "bias"), Entry::Param(b));
        }
    }
}

impl<T: Float> Forward<T> for ConvTranspose2d<T> {
    fn forward(&self, tape: &Tape<T>, x: &Tensor<T>) -> Result<Tensor<T>> {
        let b = self.bias.as_ref().map(|b| b.on(tape));
        Ok(x.conv_transpose2d(&self.weight.on(tape), b.as_ref(), self.params)?)
    }
}
