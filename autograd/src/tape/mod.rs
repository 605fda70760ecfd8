//! The tape: a list of recorded ops in creation order, which is also a topological order, so
//! `backward` is one reverse loop. Each node keeps the closure that maps the gradient of its
//! output to the gradients of its inputs; the closure owns exactly what backward needs and is
//! dropped once it has run.

use std::collections::HashMap;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex, MutexGuard, Weak};

use crate::kernels::parallel::{CHUNK, PARALLEL_MIN};
use crate::tensor::Tensor;
use crate::{Error, Float, Result};

mod gradients;
mod record;

pub use gradients::Gradients;
pub(crate) use record::{needs_grad, record};

/// Maps the gradient of an op's output (owned, so it can be reused in place) and the flags of
/// which inputs need a gradient to one optional gradient per input, each of its input's length.
pub type BackwardFn<T> = Box<dyn FnOnce(Vec<T>, &[bool]) -> Vec<Option<Vec<T>>> + Send>;

/// Identifies a trainable parameter across steps, so gradients can be looked up by parameter.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct ParamId(u64);

impl ParamId {
    /// A process-wide unique id.
    pub fn fresh() -> Self {
        static NEXT: AtomicU64 = AtomicU64::new(0);
        ParamId(NEXT.fetch_add(1, Ordering::Relaxed))
    }
}

struct Node<T: Float> {
    op: &'static str,
    /// Tape position of each input, `None` for inputs that need no gradient.
    inputs: Vec<Option<usize>>,
    /// `None` for leaves; taken (and freed) when backward runs it.
    backward: Option<BackwardFn<T>>,
    consumed: bool,
    shape: Vec<usize>,
}

struct TapeState<T: Float> {
    nodes: Vec<Node<T>>,
    recording: bool,
    generation: u64,
    params: HashMap<ParamId, Tensor<T>>,
}

/// A recording of ops for reverse-mode differentiation. Cheap to clone (shared handle).
#[derive(Clone)]
pub struct Tape<T: Float> {
    state: Arc<Mutex<TapeState<T>>>,
}

/// Where a tensor sits on a tape. The link is weak so that tensors saved inside backward
/// closures can never keep their own tape alive (no reference cycles).
#[derive(Clone)]
pub(crate) struct NodeRef<T: Float> {
    tape: Weak<Mutex<TapeState<T>>>,
    id: usize,
    generation: u64,
}

impl<T: Float> NodeRef<T> {
    fn tape(&self) -> Option<Tape<T>> {
        self.tape.upgrade().map(|state| Tape { state })
    }

    fn on(&self, tape: &Tape<T>) -> bool {
        std::ptr::eq(self.tape.as_ptr(), Arc::as_ptr(&tape.state))
    }
}

impl<T: Float> Default for Tape<T> {
    fn default() -> Self {
        Self::new()
    }
}

impl<T: Float> Tape<T> {
    pub fn new() -> Self {
        Tape {
            state: Arc::new(Mutex::new(TapeState {
                nodes: Vec::new(),
                recording: true,
                generation: 0,
                params: HashMap::new(),
            })),
        }
    }

    fn lock(&self) -> MutexGuard<'_, TapeState<T>> {
        self.state
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner())
    }

    fn same(&self, other: &Tape<T>) -> bool {
        Arc::ptr_eq(&self.state, &other.state)
    }

    /// Whether ops on tracked tensors are being recorded now.
    pub fn is_recording(&self) -> bool {
        self.lock().recording
    }

    /// Stops recording until the guard is dropped: inside, ops cost no tape memory and their
    /// results carry no gradient (PyTorch's `torch.no_grad()`).
    pub fn no_grad(&self) -> NoGradGuard<T> {
        let mut s = self.lock();
        let was = s.recording;
        s.recording = false;
        NoGradGuard {
            tape: self.clone(),
            was,
        }
    }

    /// Number of recorded nodes (leaves included).
    pub fn len(&self) -> usize {
        self.lock().nodes.len()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Forgets everything recorded so the tape can be reused for the next step. Tensors recorded
    /// before are refused by later ops (`Error::StaleTensor`).
    pub fn clear(&self) {
        let mut s = self.lock();
        s.nodes.clear();
        s.params.clear();
        s.generation += 1;
    }

    /// A leaf that requires a gradient, holding the values of `t`. While not recording, the
    /// values are returned untracked.
    pub fn leaf(&self, t: &Tensor<T>) -> Tensor<T> {
        let mut s = self.lock();
        if !s.recording {
            return t.detach();
        }
        let node = Self::push(&mut s, self, "leaf", Vec::new(), None, t.shape().to_vec());
        t.detach().with_node(Some(node))
    }

    /// The leaf standing for parameter `id` in this recording: the first call records it, later
    /// calls in the same recording return the same node, so a parameter used twice gets one
    /// accumulated gradient. While not recording, the values are returned untracked.
    pub fn param(&self, id: ParamId, value: &Tensor<T>) -> Tensor<T> {
        if let Some(t) = self.lock().params.get(&id) {
            return t.clone();
        }
        let leaf = self.leaf(value);
        if leaf.is_tracked() {
            self.lock().params.insert(id, leaf.clone());
        }
        leaf
    }

    fn push(
        s: &mut TapeState<T>,
        tape: &Tape<T>,
        op: &'static str,
        inputs: Vec<Option<usize>>,
        backward: Option<BackwardFn<T>>,
        shape: Vec<usize>,
    ) -> NodeRef<T> {
        let id = s.nodes.len();
        s.nodes.push(Node {
            op,
            inputs,
            backward,
            consumed: false,
            shape,
        });
        NodeRef {
            tape: Arc::downgrade(&tape.state),
            id,
            generation: s.generation,
        }
    }

    /// Runs backward from the scalar `root` and returns the gradient of every leaf it reaches.
    /// The closures on the way are consumed and freed.
    pub fn backward(&self, root: &Tensor<T>) -> Result<Gradients<T>> {
        self.backward_retaining(root, &[])
    }

    /// As `backward`, and also keeps the gradient of each recorded intermediate in `retain`
    /// (PyTorch's `retain_grad`), found afterwards with `Gradients::get`.
    pub fn backward_retaining(
        &self,
        root: &Tensor<T>,
        retain: &[&Tensor<T>],
    ) -> Result<Gradients<T>> {
        if root.numel() != 1 {
            return Err(Error::Backward {
                message: format!(
                    "backward needs a single value, got shape {:?}",
                    root.shape()
                ),
            });
        }
        self.run_backward(root, vec![T::ONE], retain)
    }

    /// Runs backward from a `root` of any shape whose gradient is `seed` (same shape): the
    /// vector-Jacobian product, as PyTorch's `root.backward(seed)`.
    pub fn backward_with(&self, root: &Tensor<T>, seed: &Tensor<T>) -> Result<Gradients<T>> {
        if seed.shape() != root.shape() {
            return Err(Error::ShapeMismatch {
                op: "backward_with",
                lhs: root.shape().to_vec(),
                rhs: seed.shape().to_vec(),
            });
        }
        self.run_backward(root, seed.data().to_vec(), &[])
    }

    fn run_backward(
        &self,
        root: &Tensor<T>,
        seed: Vec<T>,
        retain: &[&Tensor<T>],
    ) -> Result<Gradients<T>> {
        let node = root.node.as_ref().ok_or_else(|| Error::Backward {
            message: "the tensor is not recorded on a tape (no input requires a gradient)".into(),
        })?;
        if !node.on(self) {
            return Err(Error::TapeMismatch { op: "backward" });
        }
        let mut s = self.lock();
        if node.generation != s.generation {
            return Err(Error::StaleTensor { op: "backward" });
        }
        let mut grads: Vec<Option<Vec<T>>> = (0..=node.id).map(|_| None).collect();
        grads[node.id] = Some(seed);
        let mut leaves = HashMap::new();
        let retained: std::collections::HashSet<usize> = retain
            .iter()
            .filter_map(|t| t.node.as_ref())
            .filter(|n| n.on(self) && n.generation == s.generation)
            .map(|n| n.id)
            .collect();
        for id in (0..=node.id).rev() {
            let Some(g) = grads[id].take() else { continue };
            let n = &mut s.nodes[id];
            if retained.contains(&id) {
                leaves.insert(id, Tensor::from_parts(g.clone(), n.shape.clone()));
            }
            if n.inputs.is_empty() && n.backward.is_none() && !n.consumed {
                leaves.insert(id, Tensor::from_parts(g, n.shape.clone()));
                continue;
            }
            let f = n.backward.take().ok_or(Error::GraphConsumed { op: n.op })?;
            n.consumed = true;
            let needs: Vec<bool> = n.inputs.iter().map(Option::is_some).collect();
            let inputs = n.inputs.clone();
            let op = n.op;
            for (input, grad) in inputs.into_iter().zip(f(g, &needs)) {
                let (Some(pid), Some(grad)) = (input, grad) else {
                    continue;
                };
                assert_eq!(
                    grad.len(),
                    crate::shape::numel(&s.nodes[pid].shape),
                    "backward of `{op}` returned a gradient of the wrong length"
                );
                match &mut grads[pid] {
                    Some(acc) => add_into(acc, &grad),
                    slot => *slot = Some(grad),
                }
            }
        }
        let params = s
            .params
            .iter()
            .filter_map(|(pid, t)| t.node.as_ref().map(|n| (*pid, n.id)))
            .collect();
        Ok(Gradients {
            tape: self.clone(),
            generation: s.generation,
            leaves,
            params,
        })
    }
}

fn add_into<T: Float>(acc: &mut [T], g: &[T]) {
    use rayon::prelude::*;
    if acc.len() >= PARALLEL_MIN {
        acc.par_chunks_mut(CHUNK)
            .zip(g.par_chunks(CHUNK))
            .for_each(|(a, b)| a.iter_mut().zip(b).for_each(|(x, y)| *x += *y));
    } else {
        acc.iter_mut().zip(g).for_each(|(x, y)| *x += *y);
    }
}

/// Restores recording when dropped.
pub struct NoGradGuard<T: Float> {
    tape: Tape<T>,
    was: bool,
}

impl<T: Float> Drop for NoGradGuard<T> {
    fn drop(&mut self) {
        self.tape.lock().recording = self.was;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn t(v: &[f64], s: &[usize]) -> Tensor<f64> {
        Tensor::from_vec(v.to_vec(), s).unwrap()
    }

    #[test]
    fn gradients_accumulate_where_a_value_is_used_twice() {
        let tape = Tape::new();
        let x = tape.leaf(&t(&[1.0, -2.0], &[2]));
        // y = sum(x * x + x) -> dy/dx = 2x + 1
        let y = x.mul(&x).unwrap().add(&x).unwrap().sum().unwrap();
        let g = tape.backward(&y).unwrap();
        assert_eq!(g.get(&x).unwrap().data(), &[3.0, -3.0]);
    }

    #[test]
    fn backward_with_a_seed_is_the_gradient_of_the_seed_weighted_sum() {
        let x = t(&[0.5, -1.0, 2.0, 0.25, 1.5, -0.75], &[2, 3]);
        let seed = t(&[1.0, -2.0, 0.5, 3.0, 0.0, -1.5], &[2, 3]);
        let f = |x: &Tensor<f64>| x.mul(x)?.softmax(1);
        let tape = Tape::new();
        let xl = tape.leaf(&x);
        let vjp = tape.backward_with(&f(&xl).unwrap(), &seed).unwrap();
        let tape2 = Tape::new();
        let xl2 = tape2.leaf(&x);
        let loss = f(&xl2).unwrap().mul(&seed).unwrap().sum().unwrap();
        let want = tape2.backward(&loss).unwrap();
        let (a, b) = (vjp.get(&xl).unwrap(), want.get(&xl2).unwrap());
        assert!(
            a.allclose(b, 1e-14, 1e-15),
            "{:?} vs {:?}",
            a.data(),
            b.data()
        );
        let y = f(&tape.leaf(&x)).unwrap();
        assert!(matches!(
            tape.backward_with(&y, &t(&[1.0; 3], &[3])),
            Err(Error::ShapeMismatch { .. })
        ));
    }

    #[test]
    fn no_grad_records_nothing_and_detach_stops_gradients() {
        let tape = Tape::new();
        let x = tape.leaf(&t(&[1.0, 2.0], &[2]));
        {
            let _g = tape.no_grad();
            let y = x.exp().unwrap();
            assert!(!y.is_tracked());
        }
        assert_eq!(tape.len(), 1);
        let y = x.mul(&x.detach()).unwrap().sum().unwrap(); // d/dx = x (detached factor is a constant)
        let g = tape.backward(&y).unwrap();
        assert_eq!(g.get(&x).unwrap().data(), &[1.0, 2.0]);
    }

    #[test]
    fn params_share_one_node_and_tape_clears() {
        let tape = Tape::new();
        let id = ParamId::fresh();
        let w = t(&[3.0], &[1]);
        let a = tape.param(id, &w);
        let b = tape.param(id, &w);
        let y = a.mul(&b).unwrap().sum().unwrap(); // w^2 -> 2w
        let g = tape.backward(&y).unwrap();
        assert_eq!(g.param(id).unwrap().data(), &[6.0]);
        assert!(matches!(
            tape.backward(&y),
            Err(Error::GraphConsumed { .. })
        ));
        tape.clear();
        assert!(tape.is_empty());
        assert!(matches!(a.exp(), Err(Error::StaleTensor { .. })));
    }

    #[test]
    fn mixing_tapes_and_non_scalar_roots_are_errors() {
        let (t1, t2) = (Tape::new(), Tape::new());
        let a = t1.leaf(&t(&[1.0], &[1]));
        let b = t2.leaf(&t(&[1.0], &[1]));
        assert!(matches!(a.add(&b), Err(Error::TapeMismatch { .. })));
        let v = a.mul_scalar(2.0).unwrap().broadcast_to(&[3]).unwrap();
        assert!(matches!(t1.backward(&v), Err(Error::Backward { .. })));
    }

    #[test]
    fn retained_intermediates_get_their_gradient() {
        let tape = Tape::new();
        let x = tape.leaf(&t(&[1.0, 2.0], &[2]));
        let h = x.mul_scalar(3.0).unwrap();
        let y = h.mul(&h).unwrap().sum().unwrap(); // dy/dh = 2h = 6x
        let g = tape.backward_retaining(&y, &[&h]).unwrap();
        assert_eq!(g.get(&h).unwrap().data(), &[6.0, 12.0]);
        assert_eq!(g.get(&x).unwrap().data(), &[18.0, 36.0]);
    }

    #[test]
    fn dropping_the_tape_frees_it_even_with_saved_tensors() {
        let tape = Tape::new();
        let x = tape.leaf(&t(&[1.0, 2.0], &[2]));
        let _y = x.mul(&x).unwrap();
        let weak = Arc::downgrade(&tape.state);
        drop(tape);
        assert!(weak.upgrade().is_none());
    }
}
