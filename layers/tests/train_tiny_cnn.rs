//! End to end: a tiny CNN built from the crate's modules learns a synthetic task with AdamW.
//! Images are 8x8 with one bright bar, horizontal (class 0) or vertical (class 1), at a random
//! place, plus noise. A model that has not learnt cannot beat ln 2 = 0.693 on balanced classes.

use autograd::{Tape, Tensor};
use layers::optim::{Optimizer, Rule, Schedule};
use layers::{
    BasicBlock, BatchNorm2d, BnConfig, Conv2d, Entry, Forward, Init, Linear, Module, Relu,
    Sequential,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

struct TinyCnn {
    features: Sequential<f32>,
    head: Linear<f32>,
}

impl Module<f32> for TinyCnn {
    fn visit<'a>(&'a self, prefix: &str, f: &mut dyn FnMut(&str, Entry<'a, f32>)) {
        self.features.visit(&layers::child(prefix, "features"), f);
        self.head.visit(&layers::child(prefix, "head"), f);
    }
}

impl TinyCnn {
    fn new(init: &mut Init) -> Self {
        let bn = BnConfig::torch();
        let features = Sequential::new()
            .push(Conv2d::square(1, 6, 3, 1, 1, false, init).unwrap())
            .push(BatchNorm2d::new(6, bn).unwrap())
            .push(Relu)
            .push(BasicBlock::new(6, 6, 1, true, bn, init).unwrap());
        TinyCnn {
            features,
            head: Linear::new(6, 2, true, init).unwrap(),
        }
    }

    /// Logits (B, 2).
    fn forward(&self, tape: &Tape<f32>, x: &Tensor<f32>) -> Tensor<f32> {
        let b = x.shape()[0];
        let f = self.features.forward(tape, x).unwrap();
        let pooled = f.global_avg_pool2d().unwrap().reshape(&[b, 6]).unwrap();
        self.head.forward(tape, &pooled).unwrap()
    }
}

/// A batch of images and one-hot labels.
fn batch(rng: &mut ChaCha8Rng, n: usize) -> (Tensor<f32>, Tensor<f32>, Vec<usize>) {
    let mut img = vec![0f32; n * 64];
    let mut onehot = vec![0f32; n * 2];
    let mut labels = Vec::new();
    for i in 0..n {
        let class = i % 2;
        let at = rng.gen_range(1..7);
        for j in 0..8 {
            let (r, c) = if class == 0 { (at, j) } else { (j, at) };
            img[i * 64 + r * 8 + c] = 1.0;
        }
        for v in &mut img[i * 64..(i + 1) * 64] {
            *v += rng.gen_range(-0.3..0.3);
        }
        onehot[i * 2 + class] = 1.0;
        labels.push(class);
    }
    (
        Tensor::from_vec(img, &[n, 1, 8, 8]).unwrap(),
        Tensor::from_vec(onehot, &[n, 2]).unwrap(),
        labels,
    )
}

fn cross_entropy(logits: &Tensor<f32>, onehot: &Tensor<f32>) -> Tensor<f32> {
    let n = logits.shape()[0] as f64;
    logits
        .log_softmax(1)
        .unwrap()
        .mul(onehot)
        .unwrap()
        .sum()
        .unwrap()
        .mul_scalar(-1.0 / n)
        .unwrap()
}

#[test]
fn tiny_cnn_learns_bars_with_adamw() {
    let model = TinyCnn::new(&mut Init::new(42));
    let mut opt = Optimizer::no_decay_for_1d(Rule::adamw(), &model, 1e-2, 1e-4).unwrap();
    let schedule = Schedule::MultiStep {
        milestones: vec![150],
        gamma: 0.3,
    };
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let mut recent = Vec::new();
    for step in 0..200 {
        opt.set_lr_with(|lr| schedule.lr(lr, step));
        let (x, y, _) = batch(&mut rng, 16);
        let tape = Tape::new();
        let loss = cross_entropy(&model.forward(&tape, &x), &y);
        let grads = tape.backward(&loss).unwrap();
        opt.step(&model, &grads).unwrap();
        if step >= 190 {
            recent.push(loss.item().unwrap());
        }
    }
    let train_loss = recent.iter().sum::<f32>() / recent.len() as f32;
    assert!(
        train_loss < 0.1,
        "training loss {train_loss} (chance 0.693)"
    );

    model.eval();
    let (x, y, labels) = batch(&mut ChaCha8Rng::seed_from_u64(1000), 64);
    let logits = model.forward(&Tape::new(), &x);
    let eval_loss = cross_entropy(&logits, &y).item().unwrap();
    let correct = labels
        .iter()
        .enumerate()
        .filter(|(i, &c)| {
            let (l0, l1) = (logits.data()[i * 2], logits.data()[i * 2 + 1]);
            (l1 > l0) == (c == 1)
        })
        .count();
    assert!(eval_loss < 0.2, "held-out loss {eval_loss}");
    assert!(correct >= 60, "held-out accuracy {correct}/64");
}
