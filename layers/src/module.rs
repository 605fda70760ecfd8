//! The module pattern: a module owns its parameters and buffers and shows them to a visitor
//! under the dotted names PyTorch's `state_dict` would give them (`layer1_1.0.conv1.weight`).
//! Everything else (listing, counting, train/eval, checkpoints, optimizers) is built on that
//! one `visit` method, so a composite module only has to name its children once.
//!
//! Values live behind locks (not `RefCell`) so that modules stay `Send + Sync`, and so that
//! forward can take `&self` while batch norm updates its running statistics and an optimizer
//! writes new parameter values.

use std::sync::atomic::{AtomicBool, AtomicI64, Ordering};
use std::sync::RwLock;

use autograd::{Float, ParamId, Tape, Tensor};

use crate::{Error, Result};

/// A trainable tensor with a process-unique id, under which the tape records it and reports
/// its gradient (`grads.param(p.id())`).
pub struct Param<T: Float> {
    id: ParamId,
    value: RwLock<Tensor<T>>,
}

impl<T: Float> Param<T> {
    pub fn new(value: Tensor<T>) -> Self {
        Param {
            id: ParamId::fresh(),
            value: RwLock::new(value.detach()),
        }
    }

    pub fn id(&self) -> ParamId {
        self.id
    }

    /// The current value (a cheap shared handle, not recorded on any tape).
    pub fn value(&self) -> Tensor<T> {
        read(&self.value).clone()
    }

    pub fn shape(&self) -> Vec<usize> {
        read(&self.value).shape().to_vec()
    }

    pub fn numel(&self) -> usize {
        read(&self.value).numel()
    }

    /// Replaces the value; the shape must stay the same.
    pub fn set(&self, value: Tensor<T>) -> Result<()> {
        set_same_shape("Param::set", &self.value, value)
    }

    /// The parameter as a leaf of `tape` (one node per recording, however often it is used).
    pub fn on(&self, tape: &Tape<T>) -> Tensor<T> {
        tape.param(self.id, &self.value())
    }
}

/// A non-trainable tensor saved with the module (batch norm's running mean and variance).
pub struct Buffer<T: Float> {
    value: RwLock<Tensor<T>>,
}

impl<T: Float> Buffer<T> {
    pub fn new(value: Tensor<T>) -> Self {
        Buffer {
            value: RwLock::new(value.detach()),
        }
    }

    pub fn value(&self) -> Tensor<T> {
        read(&self.value).clone()
    }

    pub fn shape(&self) -> Vec<usize> {
        read(&self.value).shape().to_vec()
    }

    pub fn set(&self, value: Tensor<T>) -> Result<()> {
        set_same_shape("Buffer::set", &self.value, value)
    }
}

/// An integer buffer of shape `()`, saved as int64 like PyTorch's `num_batches_tracked`.
#[derive(Default)]
pub struct Counter(AtomicI64);

impl Counter {
    pub fn get(&self) -> i64 {
        self.0.load(Ordering::Relaxed)
    }

    pub fn set(&self, v: i64) {
        self.0.store(v, Ordering::Relaxed)
    }

    pub fn increment(&self) {
        self.0.fetch_add(1, Ordering::Relaxed);
    }
}

/// The train/eval switch of a module whose forward depends on it (batch norm, dropout).
/// Modules start in training mode, as in PyTorch.
pub struct TrainFlag(AtomicBool);

impl Default for TrainFlag {
    fn default() -> Self {
        TrainFlag(AtomicBool::new(true))
    }
}

impl TrainFlag {
    pub fn get(&self) -> bool {
        self.0.load(Ordering::Relaxed)
    }

    pub fn set(&self, training: bool) {
        self.0.store(training, Ordering::Relaxed)
    }
}

/// One thing a module holds, as shown to a visitor.
#[derive(Clone, Copy)]
pub enum Entry<'a, T: Float> {
    Param(&'a Param<T>),
    Buffer(&'a Buffer<T>),
    Counter(&'a Counter),
    /// Not a state_dict entry: the mode switch, visited so that `train()`/`eval()` reach it.
    Mode(&'a TrainFlag),
}

/// Something that owns parameters and buffers.
pub trait Module<T: Float>: Send + Sync {
    /// Calls `f` with every entry this module holds, each named by its dotted path under
    /// `prefix` ("" at the top), in registration order, which is PyTorch's state_dict order.
    fn visit<'a>(&'a self, prefix: &str, f: &mut dyn FnMut(&str, Entry<'a, T>));

    /// Parameters with their names, in state_dict order.
    fn named_parameters(&self) -> Vec<(String, &Param<T>)> {
        let mut out = Vec::new();
        self.visit("", &mut |name, e| {
            if let Entry::Param(p) = e {
                out.push((name.to_string(), p));
            }
        });
        out
    }

    /// Every state_dict entry (parameters, buffers, counters) with its name, in order.
    fn state_entries(&self) -> Vec<(String, Entry<'_, T>)> {
        let mut out = Vec::new();
        self.visit("", &mut |name, e| {
            if !matches!(e, Entry::Mode(_)) {
                out.push((name.to_string(), e));
            }
        });
        out
    }

    /// Number of trainable scalars (buffers excluded, as PyTorch's `numel` over parameters).
    fn num_parameters(&self) -> usize {
        self.named_parameters().iter().map(|(_, p)| p.numel()).sum()
    }

    /// Sets every mode switch inside to training (`true`) or evaluation (`false`).
    fn set_training(&self, training: bool) {
        self.visit("", &mut |_, e| {
            if let Entry::Mode(m) = e {
                m.set(training);
            }
        });
    }

    fn train(&self) {
        self.set_training(true)
    }

    fn eval(&self) {
        self.set_training(false)
    }
}

/// A module with one input and one output, so that it can be chained in a `Sequential`.
pub trait Forward<T: Float>: Module<T> {
    fn forward(&self, tape: &Tape<T>, x: &Tensor<T>) -> Result<Tensor<T>>;
}

/// `prefix.name`, or `name` at the top level.
pub fn child(prefix: &str, name: &str) -> String {
    if prefix.is_empty() {
        name.to_string()
    } else {
        format!("{prefix}.{name}")
    }
}

fn read<V>(lock: &RwLock<V>) -> std::sync::RwLockReadGuard<'_, V> {
    lock.read().unwrap_or_else(|poisoned| poisoned.into_inner())
}

fn set_same_shape<T: Float>(
    op: &'static str,
    lock: &RwLock<Tensor<T>>,
    value: Tensor<T>,
) -> Result<()> {
    let mut slot = lock
        .write()
        .unwrap_or_else(|poisoned| poisoned.into_inner());
    if slot.shape() != value.shape() {
        return Err(autograd::Error::ShapeMismatch {
            op,
            lhs: slot.shape().to_vec(),
            rhs: value.shape().to_vec(),
        }
        .into());
    }
    *slot = value.detach();
    Ok(())
}

/// Refuses a channel count of zero or a size that cannot work, naming the module.
pub(crate) fn require(module: &'static str, ok: bool, message: impl Into<String>) -> Result<()> {
    if ok {
        Ok(())
    } else {
        Err(Error::config(module, message))
    }
}
