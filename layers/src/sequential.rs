//! A chain of one-input modules, named "0", "1", ... as `torch.nn.Sequential` names them.

use autograd::{Float, Tape, Tensor};

use crate::module::{child, Entry, Forward, Module};
use crate::Result;

#[derive(Default)]
pub struct Sequential<T: Float> {
    layers: Vec<Box<dyn Forward<T>>>,
}

impl<T: Float> Sequential<T> {
    pub fn new() -> Self {
        Sequential { layers: Vec::new() }
    }

    /// Appends a layer (builder style).
    pub fn push(mut self, layer: impl Forward<T> + 'static) -> Self {
        self.layers.push(Box::new(layer));
        self
    }

    pub fn len(&self) -> usize {
        self.layers.len()
    }

    pub fn is_empty(&self) -> bool {
        self.layers.is_empty()
    }
}

impl<T: Float> Module<T> for Sequential<T> {
    fn visit<'a>(&'a self, prefix: &str, f: &mut dyn FnMut(&str, Entry<'a, T>)) {
        for (i, layer) in self.layers.iter().enumerate() {
            layer.visit(&child(prefix, &i.to_string()), f);
        }
    }
}

impl<T: Float> Forward<T> for Sequential<T> {
    fn forward(&self, tape: &Tape<T>, x: &Tensor<T>) -> Result<Tensor<T>> {
        let mut y = x.clone();
        for layer in &self.layers {
            y = layer.forward(tape, &y)?;
        }
        Ok(y)
    }
}
