//! What a training run is told: every key of its TOML config and the reference's defaults.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::data::{DataConfig, DatasetLayout, Supervision};
use crate::error::{Error, Result};
use crate::loss::LossWeights;
use crate::model::{memory, ModelConfig, MIN_SIDE};
use crate::train::preset::Preset;
use crate::train::selection::SelectionMetric;
use crate::train::selfsup::{crop_size, min_input_size};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OptimConfig {
    pub lr: f64,
    pub weight_decay: f64,
    /// MultiStepLR milestones (epochs) and factor.
    pub milestones: Vec<usize>,
    pub gamma: f64,
    /// Clip the gradients to this total L2 norm before each step (`clip_grad_norm_`); the
    /// reference does not clip. With batch 1, one frame's large gradient otherwise moves every
    /// weight a few learning rates at once through Adam's moments.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub clip_grad_norm: Option<f64>,
}

impl Default for OptimConfig {
    fn default() -> Self {
        OptimConfig {
            lr: 1e-3,
            weight_decay: 0.05,
            milestones: vec![5, 10, 20],
            gamma: 0.5,
            clip_grad_norm: None,
        }
    }
}

/// Everything a training run is told; printed at the start and saved beside its outputs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrainConfig {
    /// The reference protocol this config started from (`train::preset`); the keys below
    /// hold its values, and any the TOML or the command line set replace them.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub preset: Option<Preset>,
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
    /// Continue from `<out>/last.safetensors` (an error if there is none).
    pub resume: bool,
    /// Replace a run already in `out` (its files are removed first); without it, and without
    /// `resume`, such a folder is refused.
    pub force: bool,
    /// Validate (and so choose `model_best`) with each frame's own batch-norm statistics
    /// rather than the running ones the reference uses (see `EvalConfig::frame_statistics`).
    pub frame_statistics: bool,
    /// Before each epoch's checkpoint, replace the running batch-norm statistics by those of
    /// this many training frames (`train::recalibrate`); 0 keeps the momentum average, as the
    /// reference does.
    pub recalibrate_batch_norm_frames: usize,
    /// Probability that a training sample is replaced by a zoom into its upper part
    /// (`train::look_up`): 0, the reference, never.
    pub look_up_probability: f64,
    /// What picks `model_best`; absent: the validation IoU where the validation split has
    /// freespace ground truth, else its loss, else (no validation split) the training loss.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub selection: Option<SelectionMetric>,
}

impl Default for TrainConfig {
    fn default() -> Self {
        TrainConfig {
            preset: None,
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
            force: false,
            frame_statistics: false,
            recalibrate_batch_norm_frames: 0,
            look_up_probability: 0.0,
            selection: None,
        }
    }
}

impl TrainConfig {
    /// Reads a TOML config: keys it leaves out keep their defaults, a key that is not one of
    /// the config's is an error that suggests the nearest one (a typo must not silently run
    /// with the default).
    pub fn from_toml_file(path: &Path) -> Result<TrainConfig> {
        TrainConfig::load(Some(path), None)
    }

    /// The config of a run: the built-in defaults, then `preset` (else the TOML's `preset`
    /// key), then the keys the TOML at `path` sets, each later one winning.
    pub fn load(path: Option<&Path>, preset: Option<Preset>) -> Result<TrainConfig> {
        let Some(path) = path else {
            return Ok(preset.map_or_else(TrainConfig::default, Preset::config));
        };
        let text = std::fs::read_to_string(path).map_err(Error::io("read", path))?;
        let bad = |source: toml::de::Error| Error::ConfigFile {
            path: path.to_path_buf(),
            hint: nearest_key_hint(source.message()),
            source: Box::new(source),
        };
        // Parsed on its own first, so that a typo is reported with its line.
        let own: TrainConfig = toml::from_str(&text).map_err(bad)?;
        let Some(preset) = preset.or(own.preset) else {
            return Ok(own);
        };
        let keys: toml::Table = toml::from_str(&text).map_err(bad)?;
        let mut merged = toml::Table::try_from(preset.config())?;
        overlay(&mut merged, keys);
        let mut cfg = TrainConfig::deserialize(toml::Value::Table(merged)).map_err(bad)?;
        cfg.preset = Some(preset);
        Ok(cfg)
    }

    /// Refuses, naming the key, every setting that cannot work, before anything is
    /// allocated or written: sizes the model or the machine cannot take, and rates, weights
    /// and budgets that are negative or not numbers.
    pub fn validate(&self) -> Result<()> {
        let bad = |m: String| Err(Error::Config(m));
        if self.batch_size == 0 {
            return bad("batch_size must be at least 1".into());
        }
        if self.epochs == 0 {
            return bad("epochs must be at least 1".into());
        }
        let (min_h, min_w) = min_input_size();
        let (h, w) = (self.data.height, self.data.width);
        if h < min_h || w < min_w {
            let (rows, cols) = crop_size(h, w);
            return bad(format!(
                "data.height x data.width {h} x {w} is too small: the model needs {MIN_SIDE} x \
                 {MIN_SIDE} after the self-supervision crop ({rows} rows, {cols} columns), so \
                 at least {min_h} x {min_w}"
            ));
        }
        let m = &self.model;
        if m.base_channels == 0 {
            return bad("model.base_channels must be at least 1".into());
        }
        if !(0.0..=1.0).contains(&self.look_up_probability) {
            return bad(format!(
                "look_up_probability must be in [0, 1], got {}",
                self.look_up_probability
            ));
        }
        if !(0.0..1.0).contains(&m.dropout) {
            return bad(format!(
                "model.dropout must be in [0, 1), got {}",
                m.dropout
            ));
        }
        let mut positive = vec![
            ("optim.lr", self.optim.lr),
            ("optim.gamma", self.optim.gamma),
        ];
        if let Some(width) = self.data.footprint_width_m {
            positive.push(("data.footprint_width_m", width));
        }
        if let Some(norm) = self.optim.clip_grad_norm {
            positive.push(("optim.clip_grad_norm", norm));
        }
        for (key, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return bad(format!("{key} must be a positive number, got {v}"));
            }
        }
        let l = &self.loss;
        let non_negative = [
            ("optim.weight_decay", self.optim.weight_decay),
            ("time_budget_minutes", self.time_budget_minutes),
            ("loss.ss", l.ss),
            ("loss.se", l.se),
            ("loss.ce", l.ce),
            ("loss.sn", l.sn),
            ("loss.ce_negative", l.ce_negative),
        ];
        for (key, v) in non_negative {
            if !(v.is_finite() && v >= 0.0) {
                return bad(format!("{key} must be a number >= 0, got {v}"));
            }
        }
        if l.ss + l.se + l.ce + l.sn == 0.0 {
            return bad("every loss weight is 0: nothing would be learned".into());
        }
        if self.data.supervision == Supervision::GroundTruth
            && self.data.layout == DatasetLayout::Rellis
        {
            return bad(
                "data.supervision = \"ground_truth\" needs freespace ground truth, which \
                 RELLIS-3D does not have"
                    .into(),
            );
        }
        if self.selection == Some(SelectionMetric::Iou) && self.data.layout == DatasetLayout::Rellis
        {
            return bad(
                "selection = \"iou\" needs freespace ground truth, which RELLIS-3D does not \
                 have: use \"validation_loss\" (the reference's) or \"loss\""
                    .into(),
            );
        }
        memory::check_fits(&self.model, self.batch_size, h, w, true).map_err(Error::TooLarge)
    }

    /// The wall time after which the run stops, if it has a budget.
    pub fn time_budget_seconds(&self) -> Option<f64> {
        (self.time_budget_minutes > 0.0).then_some(self.time_budget_minutes * 60.0)
    }
}

/// Writes every key of `keys` over `base`, descending into tables both have.
pub(crate) fn overlay(base: &mut toml::Table, keys: toml::Table) {
    for (key, value) in keys {
        match (base.get_mut(&key), value) {
            (Some(toml::Value::Table(inner)), toml::Value::Table(value)) => overlay(inner, value),
            (_, value) => {
                base.insert(key, value);
            }
        }
    }
}

/// Reads any config struct from a TOML file, with the file named and the nearest key
/// suggested when a key is unknown.
pub fn read_toml<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T> {
    let text = std::fs::read_to_string(path).map_err(Error::io("read", path))?;
    toml::from_str(&text).map_err(|source: toml::de::Error| Error::ConfigFile {
        path: path.to_path_buf(),
        hint: nearest_key_hint(source.message()),
        source: Box::new(source),
    })
}

/// "; did you mean `x`?" for serde's "unknown field `y`, expected one of `a`, `b`" (the
/// nearest by edit distance), else nothing.
pub(crate) fn nearest_key_hint(message: &str) -> String {
    let Some(rest) = message.strip_prefix("unknown field `") else {
        return String::new();
    };
    let Some((unknown, expected)) = rest.split_once('`') else {
        return String::new();
    };
    expected
        .split('`')
        .skip(1)
        .step_by(2)
        .min_by_key(|candidate| edit_distance(unknown, candidate))
        .map_or(String::new(), |best| format!("; did you mean `{best}`?"))
}

/// Levenshtein distance over characters.
fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut diagonal = row[0];
        row[0] = i + 1;
        for (j, &cb) in b.iter().enumerate() {
            let above = row[j + 1];
            row[j + 1] = (above + 1)
                .min(row[j] + 1)
                .min(diagonal + usize::from(ca != cb));
            diagonal = above;
        }
    }
    row[b.len()]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_nearest_key_is_suggested() {
        let hint = nearest_key_hint(
            "unknown field `skip_bad_frame`, expected one of `layout`, `root`, `skip_bad_frames`",
        );
        assert_eq!(hint, "; did you mean `skip_bad_frames`?");
        assert_eq!(nearest_key_hint("invalid type: string"), "");
        assert_eq!(edit_distance("kitten", "sitting"), 3);
        assert_eq!(edit_distance("", "abc"), 3);
    }

    #[test]
    fn the_smallest_accepted_size_trains_and_one_less_is_refused() {
        let (h, w) = min_input_size();
        let at = |height, width| TrainConfig {
            data: DataConfig {
                height,
                width,
                ..DataConfig::default()
            },
            ..TrainConfig::default()
        };
        assert!(at(h, w).validate().is_ok());
        for (height, width) in [(h - 1, w), (h, w - 1)] {
            let e = at(height, width).validate().unwrap_err().to_string();
            assert!(e.contains(&format!("at least {h} x {w}")), "{e}");
        }
        // Both sides of the cropped copy reach the model's minimum exactly.
        let (rows, cols) = crop_size(h, w);
        assert!(h - rows >= MIN_SIDE && w - cols >= MIN_SIDE);
        assert!((h - 1) - crop_size(h - 1, w).0 < MIN_SIDE);
    }
}
