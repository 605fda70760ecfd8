//! dropout2d: zeroes whole channels of an NCHW tensor with probability `p` and scales the kept
//! ones by `1 / (1 - p)`, from a seeded ChaCha8 stream (one draw per (image, channel) in
//! row-major order); the identity in eval mode.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use crate::ops::conv::nchw;
use crate::tape::record;
use crate::{Error, Float, Result, Tensor};

/// The per-channel factors: 0 for a dropped channel, `1 / (1 - p)` for a kept one.
pub fn channel_mask(planes: usize, p: f64, seed: u64) -> Vec<f64> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let keep = 1.0 - p;
    (0..planes)
        .map(|_| {
            if rng.gen::<f64>() < keep {
                1.0 / keep
            } else {
                0.0
            }
        })
        .collect()
}

/// Every plane of `x` multiplied by its factor.
fn scale_planes<T: Float>(x: &[T], mask: &[f64], plane: usize) -> Vec<T> {
    let mut y = vec![T::ZERO; x.len()];
    y.par_chunks_mut(plane.max(1))
        .zip(x.par_chunks(plane.max(1)))
        .zip(mask)
        .for_each(|((y, x), &m)| {
            let m = T::from_f64(m);
            y.iter_mut().zip(x).for_each(|(y, x)| *y = *x * m);
        });
    y
}

impl<T: Float> Tensor<T> {
    /// Channel dropout as `torch.nn.functional.dropout2d(x, p, training=train)`, with the
    /// random stream given by `seed`.
    pub fn dropout2d(&self, p: f64, seed: u64, train: bool) -> Result<Tensor<T>> {
        let [b, c, h, w] = nchw("dropout2d", self)?;
        if !(0.0..=1.0).contains(&p) {
            return Err(Error::invalid(
                "dropout2d",
                format!("probability {p} is not in [0, 1]"),
            ));
        }
        if !train || p == 0.0 {
            return Ok(self.clone());
        }
        let mask = channel_mask(b * c, p, seed);
        let y = Tensor::from_parts(
            scale_planes(self.data(), &mask, h * w),
            self.shape().to_vec(),
        );
        record("dropout2d", y, &[self], move |dy, _| {
            vec![Some(scale_planes(&dy, &mask, h * w))]
        })
    }
}
