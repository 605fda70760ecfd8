//! Fully connected layer, y = x W^T + b, for inputs (N, in) -> (N, out).

use autograd::{Float, Tape, Tensor};

use crate::init::Init;
use crate::module::{child, require, Entry, Forward, Module, Param};
use crate::Result;

pub struct Linear<T: Float> {
    /// (out, in), as PyTorch stores it.
    pub weight: Param<T>,
    pub bias: Option<Param<T>>,
}

impl<T: Float> Linear<T> {
    /// PyTorch's default init: weight and bias U(+-1/sqrt(in)).
    pub fn new(input: usize, output: usize, bias: bool, init: &mut Init) -> Result<Self> {
        require("Linear", input > 0 && output > 0, "sizes must be positive")?;
        let weight = Param::new(init.kaiming_uniform(&[output, input]));
        let bias = bias.then(|| Param::new(init.default_bias(output, input)));
        Ok(Linear { weight, bias })
    }
}

impl<T: Float> Module<T> for Linear<T> {
    fn visit<'a>(&'a self, prefix: &str, f: &mut dyn FnMut(&str, Entry<'a, T>)) {
        f(&child(prefix, "weight"), Entry::Param(&self.weight));
        if let Some(b) = &self.bias {
            f(&child(prefix, "bias"), Entry::Param(b));
        }
    }
}

impl<T: Float> Forward<T> for Linear<T> {
    fn forward(&self, tape: &Tape<T>, x: &Tensor<T>) -> Result<Tensor<T>> {
        let y = x.matmul(&self.weight.on(tape).transpose(0, 1)?)?;
        match &self.bias {
            Some(b) => Ok(y.add(&b.on(tape))?),
            None => Ok(y),
        }
    }
}
