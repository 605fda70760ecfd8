//! Which layer fills the fusion network's four slots: the model variant's choice among the
//! reusable fusions of `layers`.

use autograd::Float;
use layers::fusion::Fusion;
use layers::{BnConfig, GuideFilterLayer, Init, StandardFusion};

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
    /// A fusion for features of `channels` channels, initialised from `init`.
    pub fn build<T: Float>(
        self,
        channels: usize,
        bn: BnConfig,
        init: &mut Init,
    ) -> layers::Result<Box<dyn Fusion<T>>> {
        Ok(match self {
            FusionKind::Gfl => Box::new(GuideFilterLayer::new(channels, true, bn, init)?),
            FusionKind::Guide => Box::new(GuideFilterLayer::new(channels, false, bn, init)?),
            FusionKind::Standard => Box::new(StandardFusion::new(channels, bn, init)?),
        })
    }
}
