//! The slot where the fusion network combines an extraction feature X with a guidance feature
//! G of the same shape (B, C, H, W): what every layer that fills it ([`GuideFilterLayer`],
//! [`StandardFusion`]) takes and returns, so that a model can swap them. Which one a model
//! uses is the model's choice.
//!
//! [`GuideFilterLayer`]: crate::GuideFilterLayer
//! [`StandardFusion`]: crate::StandardFusion

use autograd::{Float, Tape, Tensor};

use crate::module::Module;
use crate::Result;

/// What a fusion returns: the fused feature (B, C, H, W) and, for the GFL, the confidence map
/// M (B, 2, H, W) (channel 0 weights X, channel 1 weights G), kept for gradient studies.
pub struct Fused<T: Float> {
    pub output: Tensor<T>,
    pub confidence: Option<Tensor<T>>,
}

pub trait Fusion<T: Float>: Module<T> {
    /// Fuses `input` (X, the feature that is filtered) with `guidance` (G).
    fn fuse(&self, tape: &Tape<T>, input: &Tensor<T>, guidance: &Tensor<T>) -> Result<Fused<T>>;
}

/// X and G must both be (B, C, H, W) with the layer's C.
pub(crate) fn check_pair<T: Float>(
    module: &'static str,
    x: &Tensor<T>,
    g: &Tensor<T>,
    channels: usize,
) -> Result<()> {
    if x.shape() != g.shape() || x.rank() != 4 || x.shape()[1] != channels {
        return Err(crate::Error::config(
            module,
            format!(
                "input {:?} and guidance {:?} must both be (B, {channels}, H, W)",
                x.shape(),
                g.shape()
            ),
        ));
    }
    Ok(())
}
