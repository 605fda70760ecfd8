//! What selects a model variant: the fusion (GFL4, GUIDE4, STANDARD4), the width and the norm.

use layers::BnConfig;
use serde::{Deserialize, Serialize};

use crate::model::fusion_kind::FusionKind;

/// The reference's model names.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "UPPERCASE")]
pub enum Variant {
    /// Guide filter layers (confidence + decomposed dynamic filters): the paper's model.
    Gfl4,
    /// GuideNet's guided convolution: the GFL without the confidence step.
    Guide4,
    /// Plain concatenation and conv-BN-ReLU units.
    Standard4,
}

impl Variant {
    pub const ALL: [Variant; 3] = [Variant::Gfl4, Variant::Guide4, Variant::Standard4];

    /// The reference's name, as configs and checkpoints spell it.
    pub fn name(self) -> &'static str {
        match self {
            Variant::Gfl4 => "GFL4",
            Variant::Guide4 => "GUIDE4",
            Variant::Standard4 => "STANDARD4",
        }
    }

    pub fn fusion(self) -> FusionKind {
        match self {
            Variant::Gfl4 => FusionKind::Gfl,
            Variant::Guide4 => FusionKind::Guide,
            Variant::Standard4 => FusionKind::Standard,
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ModelConfig {
    pub variant: Variant,
    /// Base channel count (`bc`); 4 in every reference model. Stages use 2, 4, 8 and 16 x bc.
    pub base_channels: usize,
    /// Drop probability of the head's Dropout2d.
    pub dropout: f64,
    /// The paper's projection-free random walk (Q = K = V = F) instead of the code's 1x1 convs.
    pub projection_free_walk: bool,
    /// torch.nn.BatchNorm2d running statistics instead of the reference's SyncBatchNorm.
    pub torch_batch_norm: bool,
    /// Seed of the initialisation and of the dropout masks.
    pub seed: u64,
    /// The footprint supervision module's random walk; off (an ablation), its `gamma` is held
    /// at its initial 0, so the module is the identity: the walk is not computed, and the
    /// module's parameters are left out of the optimizer (no update, no weight decay) and
    /// saved as initialised.
    pub random_walk: bool,
}

impl Default for ModelConfig {
    fn default() -> Self {
        ModelConfig {
            variant: Variant::Gfl4,
            base_channels: 4,
            dropout: 0.1,
            projection_free_walk: false,
            torch_batch_norm: false,
            seed: 1,
            random_walk: true,
        }
    }
}

impl ModelConfig {
    /// Whether the parameter `name` (a state_dict name of the model) is held at its initial
    /// value: with the random walk off, the walk's `gamma` and projections.
    pub fn is_frozen(&self, name: &str) -> bool {
        !self.random_walk && name.starts_with("random_walk.")
    }

    pub fn batch_norm(&self) -> BnConfig {
        if self.torch_batch_norm {
            BnConfig::torch()
        } else {
            BnConfig::reference()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_variant_is_named_as_configs_spell_it() {
        for v in Variant::ALL {
            assert_eq!(serde_json::to_value(v).unwrap(), v.name());
        }
    }
}
