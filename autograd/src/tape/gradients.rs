//! What one `backward` returns: the gradient of each leaf (and retained intermediate) it
//! reached, looked up by tensor or by parameter id.

use std::collections::HashMap;

use super::{ParamId, Tape};
use crate::{Float, Tensor};

/// Gradients of the leaves one `backward` reached. Leaves it did not reach have none.
pub struct Gradients<T: Float> {
    pub(super) tape: Tape<T>,
    /// The tape's generation when backward ran: tensors of other generations have none.
    pub(super) generation: u64,
    /// By tape position: the leaves reached and the intermediates retained.
    pub(super) leaves: HashMap<usize, Tensor<T>>,
    /// The tape position of each parameter.
    pub(super) params: HashMap<ParamId, usize>,
}

impl<T: Float> Gradients<T> {
    /// The gradient of a leaf made by `Tape::leaf` or `Tape::param`, or of an intermediate
    /// named in `Tape::backward_retaining`.
    pub fn get(&self, leaf: &Tensor<T>) -> Option<&Tensor<T>> {
        let n = leaf.node.as_ref()?;
        if !n.on(&self.tape) || n.generation != self.generation {
            return None;
        }
        self.leaves.get(&n.id)
    }

    /// The gradient of the parameter recorded under `id`.
    pub fn param(&self, id: ParamId) -> Option<&Tensor<T>> {
        self.params.get(&id).and_then(|n| self.leaves.get(n))
    }

    /// Every parameter gradient, by id.
    pub fn params(&self) -> impl Iterator<Item = (ParamId, &Tensor<T>)> {
        self.params
            .iter()
            .filter_map(|(pid, n)| self.leaves.get(n).map(|g| (*pid, g)))
    }
}
