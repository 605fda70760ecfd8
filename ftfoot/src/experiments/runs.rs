//! One run of the grid (a variant at a seed): trained through the library's trainer, then its
//! `model_best` scored on every testing world, each step written to the run's folder so that
//! a second invocation skips what is finished and continues a training that stopped part-way.
//!
//! `<runs>/<variant>/seed<k>/`: `run.toml` (the config the run was started with, so that a
//! folder is never reused for a different one), `train/` (the trainer's checkpoints and
//! `log.jsonl`, `finished.json` once it returned), `eval/<test>/scores.json` and `sweep.csv`,
//! and `error.txt` while the run's last attempt failed.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use serde_json::json;

use crate::data::Source;
use crate::error::{Error, Result};
use crate::eval::metrics::FreespaceScores;
use crate::eval::run::{evaluate, EvalConfig, Scores};
use crate::experiments::spec::{BaselineRow, Conditions};
use crate::train::checkpointing::{load_trained, RunState};
use crate::train::{train, TrainConfig};

/// Where one run lives.
pub struct RunDir(pub PathBuf);

/// What happened to a run in this invocation.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Progress {
    /// Already finished before this invocation.
    Skipped,
    Trained,
    Resumed,
}

/// The scores of one run on one testing world: the model's and the baselines', each the five
/// metrics in `Metric::ALL` order (`None` where undefined).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct RunScores {
    pub frames: usize,
    pub model: [Option<f64>; 5],
    pub model_ground_iou: Option<f64>,
    pub baselines: Vec<(BaselineRow, [Option<f64>; 5])>,
    /// The same over the ground only (sky and void, or whatever the world marks so, left out
    /// of both sides).
    #[serde(default)]
    pub model_ground: Option<[Option<f64>; 5]>,
    #[serde(default)]
    pub baselines_ground: Vec<(BaselineRow, [Option<f64>; 5])>,
    /// Mean over pixels of the standard deviation of the prediction across the frames: near 0
    /// for a model that predicts the same map whatever it sees (a positional prior).
    #[serde(default)]
    pub prediction_std: Option<f64>,
    pub seconds: f64,
}

impl RunScores {
    /// The model's five scores, over the ground only where `ground_only`.
    pub fn model_on(&self, ground_only: bool) -> Option<[Option<f64>; 5]> {
        match ground_only {
            true => self.model_ground,
            false => Some(self.model),
        }
    }

    /// The baseline `row`'s five scores, over the ground only where `ground_only`.
    pub fn baseline_on(&self, row: BaselineRow, ground_only: bool) -> Option<[Option<f64>; 5]> {
        let rows = match ground_only {
            true => &self.baselines_ground,
            false => &self.baselines,
        };
        rows.iter().find(|(r, _)| *r == row).map(|(_, s)| *s)
    }
}

fn five(s: &FreespaceScores) -> [Option<f64>; 5] {
    [s.accuracy, s.precision, s.recall, s.f_score, s.iou].map(|v| v.is_finite().then_some(v))
}

/// A run's five scores as numbers, NaN where undefined.
pub fn numbers(scores: &[Option<f64>; 5]) -> [f64; 5] {
    scores.map(|v| v.unwrap_or(f64::NAN))
}

impl RunDir {
    pub fn new(runs: &Path, variant: &str, seed: u64) -> RunDir {
        RunDir(runs.join(slug(variant)).join(format!("seed{seed}")))
    }

    pub fn train_dir(&self) -> PathBuf {
        self.0.join("train")
    }

    pub fn eval_dir(&self, test: &str) -> PathBuf {
        self.0.join("eval").join(slug(test))
    }

    fn finished(&self) -> PathBuf {
        self.train_dir().join("finished.json")
    }

    /// The run's scores on `test`, if it was scored.
    pub fn scores(&self, test: &str) -> Option<RunScores> {
        let text = std::fs::read_to_string(self.eval_dir(test).join("scores.json")).ok()?;
        serde_json::from_str(&text).ok()
    }

    /// Records the error of a failed attempt (cleared by a later success).
    pub fn record_error(&self, e: &Error) {
        let path = self.0.join("error.txt");
        let _ = std::fs::create_dir_all(&self.0);
        let _ = std::fs::write(path, crate::error::chain(e));
    }

    pub fn clear_error(&self) {
        let _ = std::fs::remove_file(self.0.join("error.txt"));
    }

    /// Trains the run as `cfg` says unless it finished: a folder with a checkpoint but no
    /// `finished.json` is resumed with what is left of the time budget (the checkpoint
    /// records the time trained so far).
    pub fn train(&self, cfg: &TrainConfig) -> Result<Progress> {
        self.guard(cfg)?;
        if self.finished().exists() {
            return Ok(Progress::Skipped);
        }
        let mut cfg = cfg.clone();
        cfg.out = self.train_dir();
        let last = cfg.out.join("last.safetensors");
        let progress = if last.exists() {
            let state: RunState = layers::checkpoint::read_meta(&last)?;
            if let Some(budget) = cfg.time_budget_seconds() {
                let left = budget - state.seconds;
                if left <= 0.0 {
                    return self.finish(json!({"note": "budget spent before the resume"}));
                }
                cfg.time_budget_minutes = left / 60.0;
            }
            cfg.resume = true;
            Progress::Resumed
        } else {
            cfg.force = true; // only what an attempt that saved no epoch left behind
            Progress::Trained
        };
        let summary = train(&cfg, true)?;
        self.finish(serde_json::to_value(&summary)?)?;
        Ok(progress)
    }

    fn finish(&self, record: serde_json::Value) -> Result<Progress> {
        let path = self.finished();
        let text = serde_json::to_string_pretty(&record)?;
        std::fs::write(&path, text).map_err(Error::io("write", &path))?;
        Ok(Progress::Skipped)
    }

    /// Refuses a folder started with another config (another variant of the same name).
    fn guard(&self, cfg: &TrainConfig) -> Result<()> {
        let path = self.0.join("run.toml");
        let text = toml::to_string_pretty(cfg)?;
        // Read back through the config type, so that a key added since (with its default)
        // does not make a finished run another one.
        let same = |saved: &str| {
            toml::from_str::<TrainConfig>(saved)
                .ok()
                .and_then(|c| toml::to_string_pretty(&c).ok())
                .is_some_and(|t| t == text)
        };
        match std::fs::read_to_string(&path) {
            Ok(saved) if same(&saved) => Ok(()),
            Ok(_) => Err(Error::Config(format!(
                "{} was started with another config than this variant's: rename the variant, \
                 or remove the folder to start it again",
                path.display()
            ))),
            Err(_) => {
                std::fs::create_dir_all(&self.0).map_err(Error::io("create", &self.0))?;
                std::fs::write(&path, text).map_err(Error::io("write", &path))
            }
        }
    }

    /// Scores `model_best` on the testing split under `root` unless already scored.
    pub fn evaluate(&self, test: &Conditions, root: &Path) -> Result<Progress> {
        let out = self.eval_dir(&test.name);
        if out.join("scores.json").exists() {
            return Ok(Progress::Skipped);
        }
        let start = std::time::Instant::now();
        let (model, cfg) = load_trained(&self.train_dir().join("model_best.safetensors"))?;
        let mut data = cfg.data.clone();
        data.root = root.to_path_buf();
        let split = Source::open(&data, "testing", false)?;
        // The geometry baseline judges slopes by the platform whose truth is scored.
        let ecfg = EvalConfig {
            frame_statistics: cfg.frame_statistics,
            max_slope_deg: test.truth().platform().max_slope_deg as f64,
            ..EvalConfig::default()
        };
        let report = evaluate(&model, &split, &ecfg, true)?;
        let b = report.baselines.as_ref();
        let baselines = b.map_or_else(Vec::new, |b| {
            let rows: [(BaselineRow, &Scores); 4] = [
                (BaselineRow::Geometry, &b.geometry),
                (BaselineRow::Footprint, &b.footprint),
                (BaselineRow::RowOracle, &b.row_oracle),
                (BaselineRow::AllTraversable, &b.all_traversable),
            ];
            rows.map(|(row, s)| (row, five(&s.all), five(&s.ground)))
                .to_vec()
        });
        let scores = RunScores {
            frames: report.frames,
            model: five(&report.scores),
            model_ground_iou: Some(report.ground_scores.iou).filter(|v| v.is_finite()),
            baselines: baselines.iter().map(|&(r, all, _)| (r, all)).collect(),
            model_ground: Some(five(&report.ground_scores)),
            baselines_ground: baselines.iter().map(|&(r, _, g)| (r, g)).collect(),
            prediction_std: Some(report.dependence.prediction_std).filter(|v| v.is_finite()),
            seconds: start.elapsed().as_secs_f64(),
        };
        std::fs::create_dir_all(&out).map_err(Error::io("create", &out))?;
        let sweep = out.join("sweep.csv");
        std::fs::write(&sweep, report.sweep.to_csv()).map_err(Error::io("write", &sweep))?;
        let path = out.join("scores.json");
        let text = serde_json::to_string_pretty(&scores)?;
        std::fs::write(&path, text).map_err(Error::io("write", &path))?;
        Ok(Progress::Trained)
    }
}

/// A folder name for a row name: letters and digits kept, anything else one `-`.
pub fn slug(name: &str) -> String {
    let mut out = String::new();
    for c in name.chars() {
        if c.is_ascii_alphanumeric() {
            out.push(c.to_ascii_lowercase());
        } else if !out.ends_with('-') {
            out.push('-');
        }
    }
    out.trim_matches('-').to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_run_started_before_a_key_was_added_is_the_same_run_and_another_config_is_refused() {
        let dir = std::env::temp_dir().join(format!("ftfoot-guard-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let run = RunDir(dir.clone());
        let cfg = TrainConfig::default();
        run.guard(&cfg).unwrap();
        // The saved config without a key that has a default (as a run of an older binary
        // wrote it) is still this config.
        let path = dir.join("run.toml");
        let text = std::fs::read_to_string(&path).unwrap();
        let older: String = text
            .lines()
            .filter(|l| !l.starts_with("ce_negative"))
            .map(|l| format!("{l}\n"))
            .collect();
        assert_ne!(older, text);
        std::fs::write(&path, older).unwrap();
        run.guard(&cfg).unwrap();
        let other = TrainConfig {
            seed: cfg.seed + 1,
            ..cfg.clone()
        };
        assert!(run.guard(&other).is_err());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
