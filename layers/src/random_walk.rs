//! The footprint supervision module (docs/method.md §2.7, `RW_Module` with
//! shrink factor 1): for R0 (B, C, H, W) and N = H W,
//!
//!   Q = query_conv(R0), K = key_conv(R0) (1x1, C -> C/8, bias), V = value_conv(R0) (C -> C),
//!   A = softmax_j(Q_i . K_j) (no 1/sqrt(d) scaling), O[:, i] = sum_j V[:, j] A[i, j],
//!   feat = gamma O + R0, with the learnable scalar gamma initialised to 0.
//!
//! With `projections: false` it is the paper's projection-free form, Q = K = V = R0 (only
//! gamma is learnt). Entry order: gamma, query_conv, key_conv, value_conv.

use autograd::{random_walk, Float, RandomWalkMode, Tape, Tensor};

use crate::conv::Conv2d;
use crate::init::Init;
use crate::module::{child, require, Entry, Forward, Module, Param};
use crate::Result;

pub struct Projections<T: Float> {
    pub query_conv: Conv2d<T>,
    pub key_conv: Conv2d<T>,
    pub value_conv: Conv2d<T>,
}

pub struct RandomWalk<T: Float> {
    pub channels: usize,
    /// Shape (1,), starts at 0 so the module starts as the identity.
    pub gamma: Param<T>,
    pub projections: Option<Projections<T>>,
    /// How the op stores the N x N affinity for backward (full, or recomputed in row blocks).
    pub mode: RandomWalkMode,
}

impl<T: Float> RandomWalk<T> {
    pub fn new(channels: usize, projections: bool, init: &mut Init) -> Result<Self> {
        require(
            "RandomWalk",
            channels >= 8 || !projections,
            format!("{channels} channels: the Q/K projections need C/8 >= 1"),
        )?;
        require("RandomWalk", channels > 0, "channel count must be positive")?;
        let d = channels / 8;
        let projections = if projections {
            Some(Projections {
                query_conv: Conv2d::square(channels, d, 1, 1, 0, true, init)?,
                key_conv: Conv2d::square(channels, d, 1, 1, 0, true, init)?,
                value_conv: Conv2d::square(channels, channels, 1, 1, 0, true, init)?,
            })
        } else {
            None
        };
        Ok(RandomWalk {
            channels,
            gamma: Param::new(Tensor::zeros(&[1])),
            projections,
            mode: RandomWalkMode::Full,
        })
    }
}

impl<T: Float> Module<T> for RandomWalk<T> {
    fn visit<'a>(&'a self, prefix: &str, f: &mut dyn FnMut(&str, Entry<'a, T>)) {
        f(&child(prefix, "gamma"), Entry::Param(&self.gamma));
        if let Some(p) = &self.projections {
            p.query_conv.visit(&child(prefix, "query_conv"), f);
            p.key_conv.visit(&child(prefix, "key_conv"), f);
            p.value_conv.visit(&child(prefix, "value_conv"), f);
        }
    }
}

impl<T: Float> Forward<T> for RandomWalk<T> {
    fn forward(&self, tape: &Tape<T>, x: &Tensor<T>) -> Result<Tensor<T>> {
        let &[b, c, h, w] = x.shape() else {
            return Err(crate::Error::config(
                "RandomWalk",
                format!("input {:?} is not (B, C, H, W)", x.shape()),
            ));
        };
        require(
            "RandomWalk",
            c == self.channels,
            format!("input has {c} channels, the module {}", self.channels),
        )?;
        let n = h * w;
        let flat = |t: Tensor<T>| -> Result<Tensor<T>> {
            let rows = t.shape()[1];
            Ok(t.reshape(&[b, rows, n])?)
        };
        let o = match &self.projections {
            Some(p) => {
                let q = flat(p.query_conv.forward(tape, x)?)?;
                let k = flat(p.key_conv.forward(tape, x)?)?;
                let v = flat(p.value_conv.forward(tape, x)?)?;
                random_walk(&q, &k, &v, self.mode)?
            }
            None => {
                let f = flat(x.clone())?;
                random_walk(&f, &f, &f, self.mode)?
            }
        };
        let o = o.reshape(&[b, c, h, w])?;
        Ok(o.mul(&self.gamma.on(tape))?.add(x)?)
    }
}
