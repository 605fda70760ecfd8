//! The footprint supervision module and the head (docs/method.md §2.7-2.8):
//! one random-walk step over a softmax affinity of the fused feature, then a BasicBlock without
//! its final ReLU, Dropout2d and a 1x1 conv to two logits (channel 1 = traversable).

use autograd::{Float, Tape, Tensor};
use layers::conv::Conv2d;
use layers::random_walk::RandomWalk;
use layers::resnet::BasicBlock;
use layers::{child, BnConfig, Dropout2d, Entry, Forward, Init, Module};

pub struct Fsm<T: Float> {
    random_walk: RandomWalk<T>,
    /// Off: the walk's `gamma` stays 0, so `feat = R0` and the walk is skipped.
    walk: bool,
    layer5_1: BasicBlock<T>,
    dropout: Dropout2d,
    classifier: Conv2d<T>,
}

impl<T: Float> Fsm<T> {
    pub fn new(
        channels: usize,
        projection_free: bool,
        walk: bool,
        dropout: f64,
        seed: u64,
        bn: BnConfig,
        init: &mut Init,
    ) -> layers::Result<Self> {
        Ok(Fsm {
            random_walk: RandomWalk::new(channels, !projection_free, init)?,
            walk,
            layer5_1: BasicBlock::new(channels, channels, 1, false, bn, init)?,
            dropout: Dropout2d::new(dropout, seed)?,
            classifier: Conv2d::square(channels, 2, 1, 1, 0, true, init)?,
        })
    }

    /// Returns (feat, trav): the random-walk output and the two logits.
    pub fn forward(&self, tape: &Tape<T>, x: &Tensor<T>) -> layers::Result<(Tensor<T>, Tensor<T>)> {
        // gamma O + R0 with gamma held at 0 is R0 exactly.
        let feat = match self.walk {
            true => self.random_walk.forward(tape, x)?,
            false => x.clone(),
        };
        let y = self.layer5_1.forward(tape, &feat)?;
        let y = self.dropout.forward(tape, &y)?;
        let trav = self.classifier.forward(tape, &y)?;
        Ok((feat, trav))
    }

    pub fn dropout(&self) -> &Dropout2d {
        &self.dropout
    }
}

impl<T: Float> Module<T> for Fsm<T> {
    fn visit<'a>(&'a self, prefix: &str, f: &mut dyn FnMut(&str, Entry<'a, T>)) {
        self.random_walk.visit(&child(prefix, "random_walk"), f);
        self.layer5_1.visit(&child(prefix, "layer5_1"), f);
        let head = child(prefix, "layer5_2");
        Module::<T>::visit(&self.dropout, &child(&head, "0"), f);
        self.classifier.visit(&child(&head, "1"), f);
    }
}
