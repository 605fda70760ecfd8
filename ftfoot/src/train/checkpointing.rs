//! The checkpoints of a run: what their header holds besides the tensors ([`RunState`]), the
//! files each epoch writes, resuming from `last`, and loading a trained model for evaluation.

use std::path::{Path, PathBuf};

use layers::checkpoint;
use layers::optim::Optimizer;
use serde::{Deserialize, Serialize};

use crate::error::Result;
use crate::model::FtFoot;
use crate::train::config::TrainConfig;

/// Where a run stood when a checkpoint was written: the header metadata of every checkpoint
/// `ftfoot train` writes, one key per field.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunState {
    /// Epochs finished.
    #[serde(default)]
    pub epoch: u64,
    /// Optimizer steps taken.
    #[serde(default)]
    pub step: u64,
    /// Calls of the head's dropout so far: its masks derive from the count.
    #[serde(default)]
    pub dropout_calls: u64,
    /// The best selection metric so far.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub best_metric: Option<f64>,
    /// The run's config (model and data settings for evaluation).
    #[serde(default)]
    pub config: TrainConfig,
}

/// The checkpoint files in a run's output folder.
pub struct Checkpoints {
    dir: PathBuf,
}

impl Checkpoints {
    pub fn new(dir: &Path) -> Checkpoints {
        Checkpoints {
            dir: dir.to_path_buf(),
        }
    }

    /// `last.safetensors`: the one a resume continues from.
    pub fn last(&self) -> PathBuf {
        self.dir.join("last.safetensors")
    }

    /// `epoch_<n>` and `last` with the optimizer, and `model_best` (model only) if `improved`.
    pub fn save_epoch(
        &self,
        model: &FtFoot<f32>,
        optimizer: &Optimizer<f32>,
        state: &RunState,
        improved: bool,
    ) -> Result<()> {
        let epoch_file = self.dir.join(format!("epoch_{}.safetensors", state.epoch));
        checkpoint::save(&epoch_file, model, Some(optimizer), state)?;
        checkpoint::save(&self.last(), model, Some(optimizer), state)?;
        if improved {
            let best = self.dir.join("model_best.safetensors");
            checkpoint::save(&best, model, None, state)?;
        }
        Ok(())
    }
}

/// Loads `path` into `model` and `optimizer`, and restores the dropout's call counter.
pub fn resume(
    path: &Path,
    model: &FtFoot<f32>,
    optimizer: &mut Optimizer<f32>,
) -> Result<RunState> {
    let state: RunState = checkpoint::load(path, model, Some(optimizer))?;
    model.dropout().set_calls(state.dropout_calls);
    Ok(state)
}

/// The model saved in a checkpoint by `ftfoot train`, built with the config saved beside it.
pub fn load_trained(path: &Path) -> Result<(FtFoot<f32>, TrainConfig)> {
    let state: RunState = checkpoint::read_meta(path)?;
    let model = FtFoot::<f32>::new(state.config.model)?;
    let _: RunState = checkpoint::load(path, &model, None)?;
    Ok((model, state.config))
}
