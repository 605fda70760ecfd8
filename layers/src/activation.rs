//! ReLU as a layer, for `Sequential` chains.

use autograd::{Float, Tape, Tensor};

use crate::module::{Entry, Forward, Module};
use crate::Result;

#[derive(Default)]
pub struct Relu;

impl<T: Float> Module<T> for Relu {
    fn visit<'a>(&'a self, _prefix: &str, _f: &mut dyn FnMut(&str, Entry<'a, T>)) {}
}

impl<T: Float> Forward<T> for Relu {
    fn forward(&self, _tape: &Tape<T>, x: &Tensor<T>) -> Result<Tensor<T>> {
        Ok(x.relu()?)
    }
}
