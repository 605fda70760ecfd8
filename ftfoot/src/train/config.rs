//! What a training run is told: every key of its TOML config and the reference's defaults.

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use crate::data::DataConfig;
use crate::error::{Error, Result};
use crate::loss::LossWeights;
use crate::model::ModelConfig;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct OptimConfig {
    pub lr: f64,
    pub weight_decay: f64,
    /// MultiStepLR milestones (epochs) and factor.
    pub milestones: Vec<usize>,
    pub gamma: f64,
}

impl Default for OptimConfig {
    fn default() -> Self {
        OptimConfig {
            lr: 1e-3,
            weight_decay: 0.05,
            milestones: vec![5, 10, 20],
            gamma: 0.5,
        }
    }
}

/// Everything a training run is told; printed at the start and saved beside its outputs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct TrainConfig {
    pub data: DataConfig,
    pub model: ModelConfig,
    pub loss: LossWeights,
    pub optim: OptimConfig,
    pub epochs: usize,
    pub batch_size: usize,
    pub seed: u64,
    /// Stop (after a checkpoint) once this much wall time has passed; 0 = no limit.
    pub time_budget_minutes: f64,
    /// Steps per epoch at most; 0 = the whole split.
    pub max_steps_per_epoch: usize,
    /// Where checkpoints, the log and the config go.
    pub out: PathBuf,
    /// Log the gradient norm of every top-level module at every step.
    pub log_gradient_norms: bool,
    /// Continue from `<out>/last.safetensors` if it exists.
    pub resume: bool,
    /// Validate (and so choose `model_best`) with each frame's own batch-norm statistics
    /// rather than the running ones the reference uses (see `EvalConfig::frame_statistics`).
    pub frame_statistics: bool,
}

impl Default for TrainConfig {
    fn default() -> Self {
        TrainConfig {
            data: DataConfig::default(),
            model: ModelConfig::default(),
            loss: LossWeights::ORFD,
            optim: OptimConfig::default(),
            epochs: 50,
            batch_size: 1,
            seed: 0,
            time_budget_minutes: 0.0,
            max_steps_per_epoch: 0,
            out: PathBuf::from("runs/train"),
            log_gradient_norms: false,
            resume: false,
            frame_statistics: false,
        }
    }
}

impl TrainConfig {
    pub fn validate(&self) -> Result<()> {
        let bad = |m: &str| Err(Error::Config(m.into()));
        if self.batch_size == 0 {
            return bad("batch_size must be at least 1");
        }
        if self.data.height < 32 || self.data.width < 32 {
            return bad("data.height and data.width must be at least 32");
        }
        if self.optim.lr.is_nan() || self.optim.lr <= 0.0 {
            return bad("optim.lr must be positive");
        }
        Ok(())
    }

    /// The wall time after which the run stops, if it has a budget.
    pub fn time_budget_seconds(&self) -> Option<f64> {
        (self.time_budget_minutes > 0.0).then_some(self.time_budget_minutes * 60.0)
    }
}
