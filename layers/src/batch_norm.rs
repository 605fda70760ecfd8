//! BatchNorm2d with running statistics and `num_batches_tracked`, in the reference's flavour
//! (encoding.nn.SyncBatchNorm on one device: biased running variance, counter never
//! incremented) or torch.nn.BatchNorm2d's (unbiased running variance, counter incremented).
//!
//! In training mode every forward normalises with the batch statistics and updates the
//! running ones, also under `tape.no_grad()` (the reference's second, no-grad forward in
//! train mode does so too). In evaluation mode the running statistics are used.

use autograd::{update_running_stats, BatchNormMode, Float, Tape, Tensor};

use crate::module::{child, require, Buffer, Counter, Entry, Forward, Module, Param, TrainFlag};
use crate::Result;

/// Which running-variance update and counter behaviour to follow.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BnFlavor {
    /// encoding.nn.SyncBatchNorm, as the reference trains: biased variance, counter fixed.
    Sync,
    /// torch.nn.BatchNorm2d: unbiased variance, counter incremented per training forward.
    Torch,
}

/// Settings shared by every batch norm of a model.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BnConfig {
    pub eps: f64,
    pub momentum: f64,
    pub flavor: BnFlavor,
}

impl BnConfig {
    /// eps 1e-5, momentum 0.1, the reference's SyncBatchNorm behaviour.
    pub fn reference() -> Self {
        BnConfig {
            eps: 1e-5,
            momentum: 0.1,
            flavor: BnFlavor::Sync,
        }
    }

    /// eps 1e-5, momentum 0.1, torch.nn.BatchNorm2d's behaviour.
    pub fn torch() -> Self {
        BnConfig {
            flavor: BnFlavor::Torch,
            ..Self::reference()
        }
    }
}

impl Default for BnConfig {
    fn default() -> Self {
        Self::reference()
    }
}

pub struct BatchNorm2d<T: Float> {
    /// gamma, initialised to 1.
    pub weight: Param<T>,
    /// beta, initialised to 0.
    pub bias: Param<T>,
    pub running_mean: Buffer<T>,
    pub running_var: Buffer<T>,
    pub num_batches_tracked: Counter,
    pub config: BnConfig,
    training: TrainFlag,
}

impl<T: Float> BatchNorm2d<T> {
    pub fn new(channels: usize, config: BnConfig) -> Result<Self> {
        require(
            "BatchNorm2d",
            channels > 0,
            "channel count must be positive",
        )?;
        require(
            "BatchNorm2d",
            config.eps > 0.0 && (0.0..=1.0).contains(&config.momentum),
            format!(
                "eps {} must be > 0 and momentum {} in [0, 1]",
                config.eps, config.momentum
            ),
        )?;
        Ok(BatchNorm2d {
            weight: Param::new(Tensor::ones(&[channels])),
            bias: Param::new(Tensor::zeros(&[channels])),
            running_mean: Buffer::new(Tensor::zeros(&[channels])),
            running_var: Buffer::new(Tensor::ones(&[channels])),
            num_batches_tracked: Counter::default(),
            config,
            training: TrainFlag::default(),
        })
    }

    pub fn is_training(&self) -> bool {
        self.training.get()
    }
}

impl<T: Float> Module<T> for BatchNorm2d<T> {
    fn visit<'a>(&'a self, prefix: &str, f: &mut dyn FnMut(&str, Entry<'a, T>)) {
        f(&child(prefix, "weight"), Entry::Param(&self.weight));
        f(&child(prefix, "bias"), Entry::Param(&self.bias));
        f(
            &child(prefix, "running_mean"),
            Entry::Buffer(&self.running_mean),
        );
        f(
            &child(prefix, "running_var"),
            Entry::Buffer(&self.running_var),
        );
        f(
            &child(prefix, "num_batches_tracked"),
            Entry::Counter(&self.num_batches_tracked),
        );
        f(&child(prefix, "mode"), Entry::Mode(&self.training));
    }
}

impl<T: Float> Forward<T> for BatchNorm2d<T> {
    fn forward(&self, tape: &Tape<T>, x: &Tensor<T>) -> Result<Tensor<T>> {
        let (gamma, beta) = (self.weight.on(tape), self.bias.on(tape));
        let eps = self.config.eps;
        if !self.training.get() {
            let (rm, rv) = (self.running_mean.value(), self.running_var.value());
            let mode = BatchNormMode::Eval {
                running_mean: rm.data(),
                running_var: rv.data(),
                eps,
            };
            return Ok(x.batch_norm2d(Some(&gamma), Some(&beta), mode)?.0);
        }
        let (y, stats) = x.batch_norm2d(Some(&gamma), Some(&beta), BatchNormMode::Train { eps })?;
        if let Some(stats) = stats {
            let mut rm = self.running_mean.value().into_vec();
            let mut rv = self.running_var.value().into_vec();
            let unbiased = self.config.flavor == BnFlavor::Torch;
            update_running_stats(&mut rm, &mut rv, &stats, self.config.momentum, unbiased);
            let c = rm.len();
            self.running_mean.set(Tensor::from_vec(rm, &[c])?)?;
            self.running_var.set(Tensor::from_vec(rv, &[c])?)?;
            if unbiased {
                self.num_batches_tracked.increment();
            }
        }
        Ok(y)
    }
}
