//! The reference's protocol for each dataset as one name (`--preset`, or `preset = ...` in
//! the TOML): everything its `train_rellis.yaml` / `train_orfd.yaml` and its loaders set, as a
//! complete [`TrainConfig`]. What this project does differently on purpose (the depth
//! z-buffer, a fixed seed) stays as it is; `docs/datasets.md` lists it.
//!
//! Order, last wins: the built-in defaults, the preset, the TOML's keys, the command line's
//! flags.

use serde::{Deserialize, Serialize};

use crate::data::{DataConfig, DatasetLayout, DepthScale};
use crate::loss::LossWeights;
use crate::train::config::{OptimConfig, TrainConfig};
use crate::train::selection::SelectionMetric;

/// RELLIS-3D sequences the reference trains on, and the one it validates (and tests) on.
pub const RELLIS_TRAIN_SEQUENCES: &str = "00000,00001,00002,00003";
pub const RELLIS_VAL_SEQUENCE: &str = "00004";
/// The reference validates RELLIS-3D on the first 1000 frames of sequence 00004's window.
pub const RELLIS_VAL_FRAMES: usize = 1000;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Preset {
    Rellis,
    Orfd,
}

impl std::str::FromStr for Preset {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        match s.to_ascii_lowercase().as_str() {
            "rellis" | "rellis-3d" => Ok(Preset::Rellis),
            "orfd" => Ok(Preset::Orfd),
            _ => Err(format!("unknown preset {s:?}: rellis or orfd")),
        }
    }
}

impl Preset {
    /// The complete config the reference trains this dataset with.
    pub fn config(self) -> TrainConfig {
        let base = TrainConfig::default();
        let optim = OptimConfig {
            lr: 1e-3,
            weight_decay: 0.05,
            milestones: vec![5, 10, 20],
            gamma: 0.5,
            clip_grad_norm: None,
        };
        let data = DataConfig {
            height: 360,
            width: 640,
            ..base.data.clone()
        };
        match self {
            Preset::Rellis => TrainConfig {
                preset: Some(self),
                data: DataConfig {
                    layout: DatasetLayout::Rellis,
                    train_split: RELLIS_TRAIN_SEQUENCES.into(),
                    val_split: RELLIS_VAL_SEQUENCE.into(),
                    reference_windows: true,
                    val_frames: RELLIS_VAL_FRAMES,
                    depth_scale: Some(DepthScale::RELLIS),
                    ..data
                },
                loss: LossWeights::RELLIS,
                optim,
                epochs: 25,
                batch_size: 1,
                selection: Some(SelectionMetric::ValidationLoss),
                ..base
            },
            Preset::Orfd => TrainConfig {
                preset: Some(self),
                data: DataConfig {
                    layout: DatasetLayout::Orfd,
                    train_split: "training".into(),
                    val_split: "validation".into(),
                    val_footprint_frames_only: true,
                    depth_scale: Some(DepthScale::ORFD),
                    ..data
                },
                loss: LossWeights::ORFD,
                optim,
                epochs: 50,
                batch_size: 1,
                selection: Some(SelectionMetric::Iou),
                ..base
            },
        }
    }
}
