//! Dropout2d: whole channels, in training only.

use std::sync::atomic::{AtomicU64, Ordering};

use autograd::{Float, Tape, Tensor};

use crate::module::{child, require, Entry, Forward, Module, TrainFlag};
use crate::Result;

/// Zeroes each (sample, channel) plane with probability `p` in training and scales the rest by
/// 1/(1-p); the identity in evaluation. Each call draws a fresh mask from `seed` and a call
/// counter, so a run is reproducible from its seed.
pub struct Dropout2d {
    p: f64,
    seed: u64,
    calls: AtomicU64,
    training: TrainFlag,
}

impl Dropout2d {
    pub fn new(p: f64, seed: u64) -> Result<Self> {
        require(
            "Dropout2d",
            (0.0..1.0).contains(&p),
            format!("p must be in [0, 1), got {p}"),
        )?;
        Ok(Dropout2d {
            p,
            seed,
            calls: AtomicU64::new(0),
            training: TrainFlag::default(),
        })
    }

    /// Restarts the mask sequence (e.g. when resuming a run at a known call count).
    pub fn set_calls(&self, calls: u64) {
        self.calls.store(calls, Ordering::Relaxed)
    }

    pub fn calls(&self) -> u64 {
        self.calls.load(Ordering::Relaxed)
    }
}

impl<T: Float> Module<T> for Dropout2d {
    fn visit<'a>(&'a self, prefix: &str, f: &mut dyn FnMut(&str, Entry<'a, T>)) {
        f(&child(prefix, "mode"), Entry::Mode(&self.training));
    }
}

impl<T: Float> Forward<T> for Dropout2d {
    fn forward(&self, _tape: &Tape<T>, x: &Tensor<T>) -> Result<Tensor<T>> {
        let train = self.training.get();
        let call = if train {
            self.calls.fetch_add(1, Ordering::Relaxed)
        } else {
            0
        };
        let seed = self
            .seed
            .wrapping_mul(0x9E37_79B9_7F4A_7C15)
            .wrapping_add(call);
        Ok(x.dropout2d(self.p, seed, train)?)
    }
}
