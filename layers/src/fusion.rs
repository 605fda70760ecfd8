//! The slot where the fusion network combines an extraction feature X with a guidance feature
//! G of the same shape (B, C, H, W): the guide filter layer of the paper, or one of the two
//! ablations of section 2.11, all behind one interface so that experiments can swap them.

use autograd::{Float, Tape, Tensor};

use crate::batch_norm::BnConfig;
use crate::guide_filter::GuideFilterLayer;
use crate::init::Init;
use crate::module::Module;
use crate::standard_fusion::StandardFusion;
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

/// The three fusions of the reference code.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FusionKind {
    /// `GFL4`: confidence weighting, then decomposed dynamic filters.
    Gfl,
    /// `GUIDE4`: GuideNet's guided convolution, the GFL without the confidence step.
    Guide,
    /// `STANDARD4`: concatenation and five plain conv-BN-ReLU units.
    Standard,
}

impl FusionKind {
    pub fn build<T: Float>(
        self,
        channels: usize,
        bn: BnConfig,
        init: &mut Init,
    ) -> Result<Box<dyn Fusion<T>>> {
        Ok(match self {
            FusionKind::Gfl => Box::new(GuideFilterLayer::new(channels, true, bn, init)?),
            FusionKind::Guide => Box::new(GuideFilterLayer::new(channels, false, bn, init)?),
            FusionKind::Standard => Box::new(StandardFusion::new(channels, bn, init)?),
        })
    }
}
