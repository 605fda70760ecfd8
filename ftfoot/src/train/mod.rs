//! Training: AdamW with the reference's two parameter groups, MultiStepLR per epoch, a JSONL
//! log of every step and epoch, a checkpoint every epoch and of the best validation metric
//! (written atomically), and exact resumes (model, optimizer, schedule, dropout masks and the
//! per-step random draws, which derive from (seed, epoch, step)).

pub mod batch;
pub mod log;
pub mod selfsup;
pub mod source;
pub mod step;

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use autograd::Tape;
use indicatif::{ProgressBar, ProgressStyle};
use layers::checkpoint::{self, CheckpointMeta};
use layers::optim::{Optimizer, Rule, Schedule};
use layers::Module;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use serde_json::json;

use crate::data::{EpochLoader, LoaderConfig};
use crate::eval::run::{evaluate, EvalConfig};
use crate::loss::LossWeights;
use crate::model::{FtFoot, ModelConfig};
use batch::Batch;
use selfsup::Transform;
use source::{DataConfig, Source};
use step::{step_losses, StepInput};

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
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    #[error(transparent)]
    Data(#[from] crate::data::DataError),
    #[error(transparent)]
    Layers(#[from] layers::Error),
    #[error(transparent)]
    Tensor(#[from] autograd::Error),
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("bad config: {0}")]
    Config(String),
    #[error("{term} became {value} at epoch {epoch}, step {step}; training stopped, the last good checkpoint is {checkpoint}")]
    NonFinite {
        term: &'static str,
        value: f64,
        epoch: usize,
        step: usize,
        checkpoint: String,
    },
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> TrainError + '_ {
    move |source| TrainError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// What a finished run reports.
#[derive(Clone, Debug, Serialize)]
pub struct TrainSummary {
    pub epochs_done: usize,
    pub steps: u64,
    pub best_metric: Option<f64>,
    /// "iou" (higher is better) or "loss" (lower is better).
    pub metric: &'static str,
    pub seconds: f64,
    pub skipped_frames: usize,
}

impl TrainConfig {
    pub fn validate(&self) -> Result<(), TrainError> {
        let bad = |m: &str| Err(TrainError::Config(m.into()));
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
}

/// Trains as configured; `quiet` hides the progress bars (tests).
pub fn train(cfg: &TrainConfig, quiet: bool) -> Result<TrainSummary, TrainError> {
    cfg.validate()?;
    let start = Instant::now();
    std::fs::create_dir_all(&cfg.out).map_err(io(&cfg.out))?;
    let cfg_path = cfg.out.join("config.toml");
    let text = toml::to_string_pretty(cfg).map_err(|e| TrainError::Config(e.to_string()))?;
    std::fs::write(&cfg_path, text).map_err(io(&cfg_path))?;

    let train_set = Arc::new(Source::open(&cfg.data, &cfg.data.train_split, true)?);
    if crate::data::FrameSource::is_empty(&*train_set) {
        return Err(TrainError::Config(format!(
            "no training frames with footprints under {}",
            train_set.root().display()
        )));
    }
    let val_set = Source::open(&cfg.data, &cfg.data.val_split, false).ok();

    let model = FtFoot::<f32>::new(cfg.model)?;
    let mut optimizer =
        Optimizer::no_decay_for_1d(Rule::adamw(), &model, cfg.optim.lr, cfg.optim.weight_decay)?;
    let schedule = Schedule::MultiStep {
        milestones: cfg.optim.milestones.clone(),
        gamma: cfg.optim.gamma,
    };
    let last_path = cfg.out.join("last.safetensors");
    let (mut first_epoch, mut step, mut best) = (0usize, 0u64, None::<f64>);
    if cfg.resume && last_path.exists() {
        let meta = checkpoint::load(&last_path, &model, Some(&mut optimizer))?;
        first_epoch = meta.epoch as usize;
        step = meta.step;
        best = meta.extra.get("best_metric").and_then(|v| v.parse().ok());
        if let Some(calls) = meta.extra.get("dropout_calls").and_then(|v| v.parse().ok()) {
            model.dropout().set_calls(calls);
        }
        eprintln!(
            "resumed from {} at epoch {first_epoch}, step {step}",
            last_path.display()
        );
    }
    let log_path = cfg.out.join("log.jsonl");
    let mut log = log::JsonlLog::open(&log_path).map_err(io(&log_path))?;
    let metric = if val_set.as_ref().is_some_and(Source::has_freespace) {
        "iou"
    } else {
        "loss"
    };
    let loader_cfg = LoaderConfig {
        seed: cfg.seed,
        shuffle: true,
        prefetch: 4,
        skip_bad_frames: cfg.data.skip_bad_frames,
    };
    let tape = Tape::<f32>::new();
    let mut skipped = 0;
    let mut epochs_done = first_epoch;
    let budget = (cfg.time_budget_minutes > 0.0).then_some(cfg.time_budget_minutes * 60.0);
    let mut out_of_time = false;
    for epoch in first_epoch..cfg.epochs {
        let lr = schedule.lr(cfg.optim.lr, epoch);
        optimizer.set_lr_with(|initial| schedule.lr(initial, epoch));
        model.train();
        let mut loader = EpochLoader::new(Arc::clone(&train_set), &loader_cfg, epoch as u64);
        let planned = match cfg.max_steps_per_epoch {
            0 => loader.planned(),
            m => m.min(loader.planned()),
        };
        let bar = progress(
            quiet,
            planned as u64,
            &format!("epoch {}/{}", epoch + 1, cfg.epochs),
        );
        let epoch_start = Instant::now();
        let (mut sum, mut n_steps) = (step::LossValues::default(), 0usize);
        let mut pending = Vec::with_capacity(cfg.batch_size);
        let mut seen = 0;
        while seen < planned {
            let Some(sample) = loader.next() else { break };
            seen += 1;
            pending.push(sample?);
            if pending.len() < cfg.batch_size && seen < planned {
                continue;
            }
            let batch = Batch::stack(&pending)?;
            pending.clear();
            let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed ^ step.wrapping_mul(0x9E37_79B9));
            let transform = Transform::draw(&mut rng, cfg.data.height, cfg.data.width);
            tape.clear();
            let input = StepInput {
                rgbd: &batch.rgbd,
                normals: &batch.normals,
                footprint: &batch.footprint,
                entropy_weight: None,
            };
            let (terms, _) = step_losses(&model, &tape, &input, transform)?;
            if let Some(term) = terms.first_non_finite() {
                let value = terms.values(&cfg.loss).map(|v| v.total).unwrap_or(f64::NAN);
                return Err(TrainError::NonFinite {
                    term,
                    value,
                    epoch,
                    step: n_steps,
                    checkpoint: if last_path.exists() {
                        last_path.display().to_string()
                    } else {
                        "none (no epoch finished)".into()
                    },
                });
            }
            let values = terms.values(&cfg.loss)?;
            let total = terms.total(&cfg.loss)?;
            let grads = tape.backward(&total)?;
            let norms = cfg
                .log_gradient_norms
                .then(|| log::gradient_norms(&model, &grads));
            optimizer.step(&model, &grads)?;
            drop(grads);
            step += 1;
            n_steps += 1;
            for (acc, v) in [
                (&mut sum.ss, values.ss),
                (&mut sum.se, values.se),
                (&mut sum.ce, values.ce),
                (&mut sum.sn, values.sn),
                (&mut sum.total, values.total),
            ] {
                *acc += v;
            }
            let rate = (n_steps * cfg.batch_size) as f64 / epoch_start.elapsed().as_secs_f64();
            bar.set_message(format!(
                "loss {:.4} (ss {:.4} se {:.4} ce {:.4} sn {:.4}) {rate:.2} samples/s",
                values.total, values.ss, values.se, values.ce, values.sn
            ));
            bar.inc(batch.names.len() as u64);
            let mut record = json!({
                "kind": "step", "epoch": epoch, "step": step, "lr": lr,
                "loss": values, "transform": transform, "samples_per_s": rate,
                "frames": batch.names,
            });
            if let Some(n) = norms {
                record["grad_norms"] = json!(n);
            }
            log.write(&record).map_err(io(&log_path))?;
            if budget.is_some_and(|b| start.elapsed().as_secs_f64() > b) {
                out_of_time = true;
                break;
            }
        }
        bar.finish_and_clear();
        skipped += loader.skipped().len();
        epochs_done = epoch + 1;
        let epoch_sums = EpochSums { sum, n_steps };
        finish_epoch(
            cfg,
            &model,
            &optimizer,
            &mut log,
            &log_path,
            epoch,
            step,
            &mut best,
            metric,
            val_set.as_ref(),
            &epoch_sums,
            quiet,
        )?;
        if out_of_time {
            break;
        }
    }
    Ok(TrainSummary {
        epochs_done,
        steps: step,
        best_metric: best,
        metric,
        seconds: start.elapsed().as_secs_f64(),
        skipped_frames: skipped,
    })
}

/// The summed losses of an epoch's steps.
struct EpochSums {
    sum: step::LossValues,
    n_steps: usize,
}

/// Validation, the epoch's log line and its checkpoints (epoch, last, and best).
#[allow(clippy::too_many_arguments)]
fn finish_epoch(
    cfg: &TrainConfig,
    model: &FtFoot<f32>,
    optimizer: &Optimizer<f32>,
    log: &mut log::JsonlLog,
    log_path: &Path,
    epoch: usize,
    step: u64,
    best: &mut Option<f64>,
    metric: &'static str,
    val_set: Option<&Source>,
    sums: &EpochSums,
    quiet: bool,
) -> Result<(), TrainError> {
    let (sum, n_steps) = (&sums.sum, sums.n_steps);
    let mean = |v: f64| v / n_steps.max(1) as f64;
    let value = match val_set {
        Some(v) if metric == "iou" => {
            let report = evaluate(model, v, &EvalConfig::default(), quiet)?;
            Some(report.scores.iou)
        }
        _ => Some(mean(sum.total)),
    };
    let improved = match (value, *best) {
        (Some(v), Some(b)) => {
            if metric == "iou" {
                v > b
            } else {
                v < b
            }
        }
        (Some(_), None) => true,
        _ => false,
    };
    if improved {
        *best = value;
    }
    let mut meta = CheckpointMeta {
        epoch: epoch as u64 + 1,
        step,
        ..CheckpointMeta::default()
    };
    meta.extra
        .insert("dropout_calls".into(), model.dropout().calls().to_string());
    if let Some(b) = best {
        meta.extra.insert("best_metric".into(), b.to_string());
    }
    meta.extra.insert(
        "config".into(),
        serde_json::to_string(cfg).unwrap_or_default(),
    );
    checkpoint::save(
        &cfg.out.join(format!("epoch_{}.safetensors", epoch + 1)),
        model,
        Some(optimizer),
        &meta,
    )?;
    checkpoint::save(
        &cfg.out.join("last.safetensors"),
        model,
        Some(optimizer),
        &meta,
    )?;
    if improved {
        checkpoint::save(&cfg.out.join("model_best.safetensors"), model, None, &meta)?;
    }
    log.write(&json!({
        "kind": "epoch", "epoch": epoch, "steps": n_steps,
        "mean_loss": {"ss": mean(sum.ss), "se": mean(sum.se), "ce": mean(sum.ce), "sn": mean(sum.sn), "total": mean(sum.total)},
        "metric": metric, "value": value, "best": *best,
    }))
    .map_err(io(log_path))?;
    if !quiet {
        eprintln!(
            "epoch {}: mean loss {:.4}, validation {metric} {}",
            epoch + 1,
            mean(sum.total),
            value.map_or("-".into(), |v| format!("{v:.4}"))
        );
    }
    Ok(())
}

fn progress(quiet: bool, len: u64, prefix: &str) -> ProgressBar {
    if quiet {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::new(len);
    if let Ok(style) =
        ProgressStyle::with_template("{prefix} [{bar:30}] {pos}/{len} {elapsed_precise} {msg}")
    {
        bar.set_style(style);
    }
    bar.set_prefix(prefix.to_string());
    bar
}
