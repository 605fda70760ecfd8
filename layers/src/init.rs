//! Seeded weight initialisation, as the reference does it.
//!
//! Every `Conv2d` weight: normal(0, sigma) truncated to +-2 sigma, sigma = sqrt(1.3 * 2 / fan_in),
//! fan_in = k_h * k_w * in_channels; biases 0. `ConvTranspose2d` (and `Linear`) keep PyTorch's
//! default, kaiming-uniform with a = sqrt(5), i.e. U(+-1 / sqrt(fan_in)) with fan_in =
//! weight.shape[1] * k_h * k_w. One ChaCha stream is drawn in construction order, which is
//! the modules' registration order, so a seed fixes the whole model.

use autograd::{Float, Tensor};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

pub struct Init {
    rng: ChaCha8Rng,
}

impl Init {
    pub fn new(seed: u64) -> Self {
        Init {
            rng: ChaCha8Rng::seed_from_u64(seed),
        }
    }

    /// `weight.shape[1] * prod(kernel dims)`, PyTorch's fan-in for conv, transposed conv and linear weights.
    pub fn fan_in(shape: &[usize]) -> usize {
        shape.iter().skip(1).product()
    }

    /// The reference's conv weight: truncated normal with std sqrt(1.3 * 2 / fan_in).
    pub fn conv_weight<T: Float>(&mut self, shape: &[usize]) -> Tensor<T> {
        let std = (1.3 * 2.0 / Self::fan_in(shape).max(1) as f64).sqrt();
        self.truncated_normal(shape, std)
    }

    /// normal(0, std) redrawn until within +-2 std (scipy's `truncnorm(-2, 2, scale=std)`).
    pub fn truncated_normal<T: Float>(&mut self, shape: &[usize], std: f64) -> Tensor<T> {
        let n = shape.iter().product();
        let mut data = Vec::with_capacity(n);
        while data.len() < n {
            let z: f64 = StandardNormal.sample(&mut self.rng);
            if z.abs() <= 2.0 {
                data.push(T::from_f64(std * z));
            }
        }
        tensor(data, shape)
    }

    /// PyTorch's default weight init, U(+-1/sqrt(fan_in)).
    pub fn kaiming_uniform<T: Float>(&mut self, shape: &[usize]) -> Tensor<T> {
        let bound = 1.0 / (Self::fan_in(shape).max(1) as f64).sqrt();
        self.uniform(shape, bound)
    }

    /// PyTorch's default bias init for a layer of the given fan-in, U(+-1/sqrt(fan_in)).
    pub fn default_bias<T: Float>(&mut self, len: usize, fan_in: usize) -> Tensor<T> {
        let bound = 1.0 / (fan_in.max(1) as f64).sqrt();
        self.uniform(&[len], bound)
    }

    fn uniform<T: Float>(&mut self, shape: &[usize], bound: f64) -> Tensor<T> {
        let n = shape.iter().product();
        let data = (0..n)
            .map(|_| T::from_f64(self.rng.gen_range(-bound..=bound)))
            .collect();
        tensor(data, shape)
    }
}

fn tensor<T: Float>(data: Vec<T>, shape: &[usize]) -> Tensor<T> {
    Tensor::from_vec(data, shape).expect("length is the product of the shape by construction")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn truncated_normal_has_the_reference_spread_and_bounds() {
        let w: Tensor<f64> = Init::new(1).conv_weight(&[64, 64, 3, 3]);
        let sigma = (2.6f64 / 576.0).sqrt();
        let d = w.data();
        assert!(d.iter().all(|v| v.abs() <= 2.0 * sigma));
        let n = d.len() as f64;
        let mean = d.iter().sum::<f64>() / n;
        let std = (d.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n).sqrt();
        // The std of a standard normal truncated to +-2 is 0.8796.
        assert!(
            (std / sigma - 0.8796).abs() < 0.02,
            "std ratio {}",
            std / sigma
        );
        assert!(mean.abs() < 0.05 * sigma);
    }

    #[test]
    fn kaiming_uniform_bound_uses_shape_1_as_fan_in() {
        // A transposed conv weight (in=128, out=64, 3, 3): bound 1/sqrt(64*9) = 1/24.
        let w: Tensor<f64> = Init::new(2).kaiming_uniform(&[128, 64, 3, 3]);
        let max = w.data().iter().fold(0.0f64, |m, v| m.max(v.abs()));
        assert!(max <= 1.0 / 24.0 && max > 0.95 / 24.0, "max {max}");
    }

    #[test]
    fn same_seed_same_weights_other_seed_other_weights() {
        let a: Tensor<f32> = Init::new(7).conv_weight(&[4, 2, 3, 3]);
        let b: Tensor<f32> = Init::new(7).conv_weight(&[4, 2, 3, 3]);
        let c: Tensor<f32> = Init::new(8).conv_weight(&[4, 2, 3, 3]);
        assert_eq!(a.data(), b.data());
        assert_ne!(a.data(), c.data());
    }
}
