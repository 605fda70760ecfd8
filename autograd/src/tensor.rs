//! The dense tensor: contiguous row-major storage shared by `Arc`, a shape, and (when recorded)
//! a handle to its node on a tape. Cloning is cheap; values are never mutated in place.

use std::sync::Arc;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use crate::shape::numel;
use crate::tape::NodeRef;
use crate::{Error, Float, Result};

#[derive(Clone)]
pub struct Tensor<T: Float> {
    data: Arc<Vec<T>>,
    shape: Vec<usize>,
    pub(crate) node: Option<NodeRef<T>>,
}

impl<T: Float> std::fmt::Debug for Tensor<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let shown = 8.min(self.data.len());
        write!(f, "Tensor{:?} {:?}", self.shape, &self.data[..shown])?;
        if shown < self.data.len() {
            write!(f, " ...")?;
        }
        if self.node.is_some() {
            write!(f, " (recorded)")?;
        }
        Ok(())
    }
}

impl<T: Float> Tensor<T> {
    /// A tensor from a buffer in row-major order; the length must equal the product of `shape`.
    pub fn from_vec(data: Vec<T>, shape: &[usize]) -> Result<Self> {
        if data.len() != numel(shape) {
            return Err(Error::ElementCount {
                op: "from_vec",
                len: data.len(),
                shape: shape.to_vec(),
            });
        }
        Ok(Self::from_parts(data, shape.to_vec()))
    }

    /// Internal constructor for kernels whose output length is right by construction.
    pub(crate) fn from_parts(data: Vec<T>, shape: Vec<usize>) -> Self {
        debug_assert_eq!(data.len(), numel(&shape));
        Tensor {
            data: Arc::new(data),
            shape,
            node: None,
        }
    }

    /// The same storage under another shape with the same element count: no copy, untracked
    /// (reshape records its own node on top).
    pub(crate) fn share_with_shape(&self, shape: Vec<usize>) -> Self {
        debug_assert_eq!(self.data.len(), numel(&shape));
        Tensor {
            data: Arc::clone(&self.data),
            shape,
            node: None,
        }
    }

    pub(crate) fn with_node(mut self, node: Option<NodeRef<T>>) -> Self {
        self.node = node;
        self
    }

    pub fn full(shape: &[usize], value: T) -> Self {
        Self::from_parts(vec![value; numel(shape)], shape.to_vec())
    }

    pub fn zeros(shape: &[usize]) -> Self {
        Self::full(shape, T::ZERO)
    }

    pub fn ones(shape: &[usize]) -> Self {
        Self::full(shape, T::ONE)
    }

    /// A 0-d tensor holding one value.
    pub fn scalar(value: T) -> Self {
        Self::from_parts(vec![value], vec![])
    }

    /// `[start, start + step, ...]` below `end`, like `torch.arange`.
    pub fn arange(start: f64, end: f64, step: f64) -> Result<Self> {
        if step == 0.0 || !step.is_finite() || !start.is_finite() || !end.is_finite() {
            return Err(Error::invalid(
                "arange",
                format!("bad range {start}..{end} step {step}"),
            ));
        }
        let n = ((end - start) / step).ceil().max(0.0) as usize;
        let data = (0..n)
            .map(|i| T::from_f64(start + step * i as f64))
            .collect();
        Ok(Self::from_parts(data, vec![n]))
    }

    /// Uniform values in `[low, high)` from a seeded ChaCha8 stream (reproducible everywhere).
    pub fn uniform(shape: &[usize], low: f64, high: f64, seed: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let data = (0..numel(shape))
            .map(|_| T::from_f64(rng.gen_range(low..high)))
            .collect();
        Self::from_parts(data, shape.to_vec())
    }

    /// Normal values with the given mean and standard deviation from a seeded ChaCha8 stream.
    pub fn normal(shape: &[usize], mean: f64, std: f64, seed: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let data = (0..numel(shape))
            .map(|_| {
                let z: f64 = StandardNormal.sample(&mut rng);
                T::from_f64(mean + std * z)
            })
            .collect();
        Self::from_parts(data, shape.to_vec())
    }

    pub fn shape(&self) -> &[usize] {
        &self.shape
    }

    pub fn rank(&self) -> usize {
        self.shape.len()
    }

    pub fn numel(&self) -> usize {
        self.data.len()
    }

    /// The elements in row-major order.
    pub fn data(&self) -> &[T] {
        &self.data
    }

    pub(crate) fn data_arc(&self) -> &Arc<Vec<T>> {
        &self.data
    }

    /// The elements as an owned buffer (no copy when this is the only handle).
    pub fn into_vec(self) -> Vec<T> {
        Arc::try_unwrap(self.data).unwrap_or_else(|shared| (*shared).clone())
    }

    /// The single value of a one-element tensor.
    pub fn item(&self) -> Result<T> {
        if self.data.len() != 1 {
            return Err(Error::InvalidShape {
                op: "item",
                expected: "a single value",
                shape: self.shape.clone(),
            });
        }
        Ok(self.data[0])
    }

    /// The same values as another element type (f32 <-> f64), not recorded on any tape.
    pub fn cast<U: Float>(&self) -> Tensor<U> {
        let data = self.data.iter().map(|v| U::from_f64(v.to_f64())).collect();
        Tensor::from_parts(data, self.shape.clone())
    }

    pub fn to_f64(&self) -> Tensor<f64> {
        self.cast()
    }

    pub fn to_f32(&self) -> Tensor<f32> {
        self.cast()
    }

    /// The same values cut off from any tape: gradients do not flow through the result.
    pub fn detach(&self) -> Self {
        Tensor {
            data: Arc::clone(&self.data),
            shape: self.shape.clone(),
            node: None,
        }
    }

    /// Whether this tensor is recorded on a tape (so gradients can flow through it).
    pub fn is_tracked(&self) -> bool {
        self.node.is_some()
    }

    /// `|a - b| <= atol + rtol * |b|` elementwise, as `numpy.allclose`; false if shapes differ.
    pub fn allclose(&self, other: &Tensor<T>, rtol: f64, atol: f64) -> bool {
        self.shape == other.shape
            && self.data.iter().zip(other.data.iter()).all(|(a, b)| {
                let (a, b) = (a.to_f64(), b.to_f64());
                (a - b).abs() <= atol + rtol * b.abs() || (a.is_nan() && b.is_nan())
            })
    }

    /// The largest absolute elementwise difference (infinite if the shapes differ).
    pub fn max_abs_diff(&self, other: &Tensor<T>) -> f64 {
        if self.shape != other.shape {
            return f64::INFINITY;
        }
        self.data
            .iter()
            .zip(other.data.iter())
            .map(|(a, b)| (a.to_f64() - b.to_f64()).abs())
            .fold(0.0, f64::max)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn construction_checks_the_element_count() {
        assert!(Tensor::<f32>::from_vec(vec![1.0; 5], &[2, 3]).is_err());
        let t = Tensor::<f32>::from_vec(vec![1.0; 6], &[2, 3]).unwrap();
        assert_eq!(t.shape(), &[2, 3]);
        assert_eq!(Tensor::<f64>::scalar(2.0).shape(), &[] as &[usize]);
        assert_eq!(Tensor::<f64>::scalar(2.0).item().unwrap(), 2.0);
        assert!(matches!(
            Tensor::<f64>::zeros(&[2]).item(),
            Err(Error::InvalidShape { op: "item", .. })
        ));
    }

    #[test]
    fn arange_matches_torch() {
        let t = Tensor::<f64>::arange(0.0, 1.0, 0.25).unwrap();
        assert_eq!(t.data(), &[0.0, 0.25, 0.5, 0.75]);
        assert!(Tensor::<f64>::arange(0.0, 1.0, 0.0).is_err());
    }

    #[test]
    fn seeded_random_is_reproducible_and_has_the_asked_moments() {
        let a = Tensor::<f64>::normal(&[10000], 1.0, 2.0, 7);
        let b = Tensor::<f64>::normal(&[10000], 1.0, 2.0, 7);
        assert_eq!(a.data(), b.data());
        let mean = a.data().iter().sum::<f64>() / 1e4;
        let var = a.data().iter().map(|v| (v - mean).powi(2)).sum::<f64>() / 1e4;
        assert!((mean - 1.0).abs() < 0.1 && (var.sqrt() - 2.0).abs() < 0.1);
        let u = Tensor::<f32>::uniform(&[1000], -1.0, 3.0, 1);
        assert!(u.data().iter().all(|v| (-1.0..3.0).contains(v)));
    }

    #[test]
    fn cast_round_trips_and_allclose_compares() {
        let a = Tensor::<f64>::uniform(&[3, 4], -1.0, 1.0, 3);
        let back = a.to_f32().to_f64();
        assert!(back.allclose(&a, 1e-6, 1e-7));
        assert!(!back.allclose(&Tensor::zeros(&[3, 4]), 1e-6, 1e-7));
    }
}
