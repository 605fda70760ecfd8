//! The training loop: a [`Trainer`] owns the model, the optimizer and its schedule, the log
//! and the best metric so far; [`train`] runs it epoch by epoch.

use std::sync::Arc;
use std::time::Instant;

use autograd::Tape;
use indicatif::{ProgressBar, ProgressStyle};
use layers::optim::{clip_factor, Optimizer, Schedule};
use layers::Module;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use serde_json::json;

use crate::data::{EpochLoader, FrameSource, LoaderConfig, SkippedFrame, Source};
use crate::error::{Error, Result};
use crate::eval::run::{evaluate, EvalConfig};
use crate::model::FtFoot;
use crate::train::batch::Batch;
use crate::train::checkpointing::{self, Checkpoints, RunState, SKIPPED_FRAMES_FILE};
use crate::train::config::TrainConfig;
use crate::train::log::{self, JsonlLog};
use crate::train::look_up::maybe_look_up;
use crate::train::optimizer::run_optimizer;
use crate::train::recalibrate::recalibrate_batch_norm;
use crate::train::selection::SelectionMetric;
use crate::train::selfsup::Transform;
use crate::train::step::{step_losses, LossSums, LossValues, StepInput};
use crate::train::validation_loss::{validation_loss, ValidationLossConfig};

/// What a finished run reports.
#[derive(Clone, Debug, Serialize)]
pub struct TrainSummary {
    pub epochs_done: usize,
    pub steps: u64,
    pub best_metric: Option<f64>,
    pub metric: SelectionMetric,
    pub seconds: f64,
    /// Frames left out as bad (`skip_bad_frames`): split and frame, also written to
    /// `<out>/skipped_frames.txt`.
    pub skipped_frames: Vec<(String, SkippedFrame)>,
}

/// Trains as configured; `quiet` hides the progress bars (tests).
pub fn train(cfg: &TrainConfig, quiet: bool) -> Result<TrainSummary> {
    cfg.validate()?;
    let start = Instant::now();
    let mut trainer = Trainer::new(cfg, quiet)?;
    let out_of_time = || {
        cfg.time_budget_seconds()
            .is_some_and(|b| start.elapsed().as_secs_f64() > b)
    };
    for epoch in trainer.epochs_done..cfg.epochs {
        let (sums, stopped) = trainer.train_epoch(epoch, &out_of_time)?;
        trainer.finish_epoch(epoch, &sums)?;
        if stopped {
            break;
        }
    }
    Ok(TrainSummary {
        epochs_done: trainer.epochs_done,
        steps: trainer.step,
        best_metric: trainer.best,
        metric: trainer.metric,
        seconds: start.elapsed().as_secs_f64(),
        skipped_frames: trainer.skipped,
    })
}

/// The first parameter holding a NaN or an infinity, and that value.
fn first_non_finite_parameter(model: &FtFoot<f32>) -> Option<(String, f64)> {
    model.named_parameters().into_iter().find_map(|(name, p)| {
        let value = p.value();
        let bad = value.data().iter().find(|v| !v.is_finite())?;
        Some((name, *bad as f64))
    })
}

/// A run in progress.
struct Trainer<'a> {
    cfg: &'a TrainConfig,
    quiet: bool,
    train_set: Arc<Source>,
    val_set: Option<Source>,
    metric: SelectionMetric,
    model: FtFoot<f32>,
    optimizer: Optimizer<f32>,
    schedule: Schedule,
    checkpoints: Checkpoints,
    log: JsonlLog,
    tape: Tape<f32>,
    /// Optimizer steps over the whole run.
    step: u64,
    best: Option<f64>,
    epochs_done: usize,
    skipped: Vec<(String, SkippedFrame)>,
    /// Training time before this part of the run (a resume), and when this part started.
    prior_seconds: f64,
    started: Instant,
}

/// What one optimizer step measured.
struct Stepped {
    values: LossValues,
    /// The gradients' total L2 norm, before any clipping.
    grad_norm: f64,
    transform: Transform,
    grad_norms: Option<std::collections::BTreeMap<String, f64>>,
}

impl<'a> Trainer<'a> {
    /// Checks everything first (the output folder, the data, the model, the checkpoint to
    /// resume from), then writes the config beside the outputs: a run that cannot start
    /// changes nothing on disk.
    fn new(cfg: &'a TrainConfig, quiet: bool) -> Result<Self> {
        let checkpoints = Checkpoints::new(&cfg.out);
        checkpoints.prepare(cfg.resume, cfg.force)?;
        let train_set = Arc::new(Source::open(&cfg.data, &cfg.data.train_split, true)?);
        if train_set.is_empty() {
            return Err(Error::Config(format!(
                "no training frames with footprints under {} (split {:?})",
                train_set.root().display(),
                cfg.data.train_split
            )));
        }
        let val_set = Source::open_validation(&cfg.data)?;
        let metric = cfg
            .selection
            .unwrap_or_else(|| SelectionMetric::for_validation(val_set.as_ref()));
        if !metric.fits(val_set.as_ref()) {
            let found = match &val_set {
                Some(_) => "has no freespace ground truth",
                None => "is not there",
            };
            return Err(Error::Config(format!(
                "selection = \"{metric}\" needs a validation split, and data.val_split {:?} \
                 under {} {found}",
                cfg.data.val_split,
                cfg.data.root.display()
            )));
        }
        let model = FtFoot::<f32>::new(cfg.model)?;
        let mut optimizer = run_optimizer(&model, cfg)?;
        let last = checkpoints.last();
        let (mut epochs_done, mut step, mut best, mut prior_seconds) = (0, 0, None, 0.0);
        let mut resume_note = None;
        if cfg.resume {
            let (state, note) = checkpointing::resume(&last, cfg, &model, &mut optimizer)?;
            (epochs_done, step, best) = (state.epoch as usize, state.step, state.best_metric);
            prior_seconds = state.seconds;
            eprintln!(
                "resumed from {} at epoch {epochs_done}, step {step}",
                last.display()
            );
            if let Some(note) = &note {
                eprintln!("resume: {note}");
            }
            resume_note = Some(json!({
                "kind": "resume", "epoch": epochs_done, "step": step, "from": last,
                "lr": cfg.optim.lr, "weight_decay": cfg.optim.weight_decay, "note": note,
            }));
        }

        let cfg_path = cfg.out.join("config.toml");
        std::fs::create_dir_all(&cfg.out).map_err(Error::io("create", &cfg.out))?;
        let text = toml::to_string_pretty(cfg)?;
        std::fs::write(&cfg_path, text).map_err(Error::io("write", &cfg_path))?;
        let log_path = cfg.out.join("log.jsonl");
        let mut log = match cfg.resume {
            true => JsonlLog::open_resumed(&log_path, step, epochs_done as u64)?,
            false => JsonlLog::open(&log_path)?,
        };
        if let Some(record) = resume_note {
            log.write(&record)?;
        }
        let mut trainer = Trainer {
            cfg,
            quiet,
            metric,
            train_set,
            val_set,
            model,
            optimizer,
            schedule: Schedule::MultiStep {
                milestones: cfg.optim.milestones.clone(),
                gamma: cfg.optim.gamma,
            },
            checkpoints,
            log,
            tape: Tape::new(),
            step,
            best,
            epochs_done,
            skipped: Vec::new(),
            prior_seconds,
            started: Instant::now(),
        };
        let train_skipped = trainer.train_set.skipped_at_open().to_vec();
        trainer.record_skipped(&cfg.data.train_split, &train_skipped)?;
        if let Some(val) = trainer
            .val_set
            .as_ref()
            .map(|v| v.skipped_at_open().to_vec())
        {
            trainer.record_skipped(&cfg.data.val_split, &val)?;
        }
        Ok(trainer)
    }

    /// Adds frames skipped as bad to the run's report file (split, frame, what failed).
    fn record_skipped(&mut self, split: &str, frames: &[SkippedFrame]) -> Result<()> {
        if frames.is_empty() {
            return Ok(());
        }
        let path = self.cfg.out.join(SKIPPED_FRAMES_FILE);
        let mut text = String::new();
        for f in frames {
            text.push_str(&format!(
                "{split}\t{}\t{}\n",
                f.name,
                f.error.replace('\n', " ")
            ));
        }
        let mut file = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&path)
            .map_err(Error::io("open", &path))?;
        std::io::Write::write_all(&mut file, text.as_bytes()).map_err(Error::io("write", &path))?;
        let tagged = frames.iter().map(|f| (split.to_string(), f.clone()));
        self.skipped.extend(tagged);
        Ok(())
    }

    /// One epoch of steps (at most `max_steps_per_epoch`); also true if `out_of_time` stopped
    /// it early.
    fn train_epoch(
        &mut self,
        epoch: usize,
        out_of_time: &dyn Fn() -> bool,
    ) -> Result<(LossSums, bool)> {
        let cfg = self.cfg;
        let lr = self.schedule.lr(cfg.optim.lr, epoch);
        let schedule = &self.schedule;
        self.optimizer
            .set_lr_with(|initial| schedule.lr(initial, epoch));
        self.model.train();
        let loader_cfg = LoaderConfig {
            seed: cfg.seed,
            shuffle: true,
            prefetch: 4,
            skip_bad_frames: cfg.data.skip_bad_frames,
        };
        let mut loader = EpochLoader::new(Arc::clone(&self.train_set), &loader_cfg, epoch as u64);
        let planned = match cfg.max_steps_per_epoch {
            0 => loader.planned(),
            m => m.min(loader.planned()),
        };
        let prefix = format!("epoch {}/{}", epoch + 1, cfg.epochs);
        let bar = progress(self.quiet, planned as u64, &prefix);
        let epoch_start = Instant::now();
        let mut sums = LossSums::default();
        let mut pending = Vec::with_capacity(cfg.batch_size);
        let (mut seen, mut stopped) = (0, false);
        while seen < planned {
            let Some(sample) = loader.next() else { break };
            seen += 1;
            pending.push(sample?);
            if pending.len() < cfg.batch_size && seen < planned {
                continue;
            }
            let batch = Batch::stack_for(&pending, cfg.data.supervision)?;
            pending.clear();
            let Stepped {
                values,
                grad_norm,
                transform,
                grad_norms,
            } = self.optimize(&batch, epoch, sums.count)?;
            sums.add(&values);
            let rate = (sums.count * cfg.batch_size) as f64 / epoch_start.elapsed().as_secs_f64();
            bar.set_message(format!(
                "loss {:.4} (ss {:.4} se {:.4} ce {:.4} sn {:.4}) {rate:.2} samples/s",
                values.total, values.ss, values.se, values.ce, values.sn
            ));
            bar.inc(batch.names.len() as u64);
            let mut record = json!({
                "kind": "step", "epoch": epoch, "step": self.step, "lr": lr,
                "loss": values, "grad_norm": grad_norm, "transform": transform, "samples_per_s": rate,
                "frames": batch.names,
            });
            if let Some(n) = grad_norms {
                record["grad_norms"] = json!(n);
            }
            self.log.write(&record)?;
            if out_of_time() {
                stopped = true;
                break;
            }
        }
        bar.finish_and_clear();
        self.record_skipped(&cfg.data.train_split, loader.skipped())?;
        self.epochs_done = epoch + 1;
        Ok((sums, stopped))
    }

    /// Both forwards, the losses, their gradients and an optimizer step on `batch`; a loss
    /// that is not finite stops the run (`step_in_epoch` says where).
    fn optimize(&mut self, batch: &Batch, epoch: usize, step_in_epoch: usize) -> Result<Stepped> {
        let cfg = self.cfg;
        // The draws derive from (seed, step) alone, so a resumed run draws as a straight one.
        let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed ^ self.step.wrapping_mul(0x9E37_79B9));
        let transform = Transform::draw(&mut rng, cfg.data.height, cfg.data.width);
        let zoomed = maybe_look_up(batch, cfg.look_up_probability, &mut rng)?;
        let batch = zoomed.as_ref().unwrap_or(batch);
        self.tape.clear();
        let input = StepInput {
            rgbd: &batch.rgbd,
            normals: &batch.normals,
            footprint: &batch.ce_target,
            entropy_weight: None,
            ce_negative: cfg.loss.ce_negative,
        };
        let (terms, _) = step_losses(&self.model, &self.tape, &input, transform)?;
        if let Some(term) = terms.first_non_finite() {
            let value = terms.values(&cfg.loss).map_or(f64::NAN, |v| v.total);
            return Err(self.non_finite(term.into(), value, epoch, step_in_epoch));
        }
        let values = terms.values(&cfg.loss)?;
        let total = terms.total(&cfg.loss)?;
        let grads = self.tape.backward(&total)?;
        let grad_norms = cfg
            .log_gradient_norms
            .then(|| log::gradient_norms(&self.model, &grads));
        let grad_norm = self.optimizer.grad_norm(&self.model, &grads);
        let factor = cfg
            .optim
            .clip_grad_norm
            .map_or(1.0, |max| clip_factor(grad_norm, max));
        self.optimizer.step_scaled(&self.model, &grads, factor)?;
        // A step can turn the weights non-finite with a finite loss (a huge gradient): caught
        // here, before any checkpoint could hold them.
        if let Some((name, value)) = first_non_finite_parameter(&self.model) {
            let term = format!("parameter {name} after the optimizer step");
            return Err(self.non_finite(term, value, epoch, step_in_epoch));
        }
        self.step += 1;
        Ok(Stepped {
            values,
            grad_norm,
            transform,
            grad_norms,
        })
    }

    /// The error that stops a run whose loss or weights became non-finite.
    fn non_finite(&self, term: String, value: f64, epoch: usize, step: usize) -> Error {
        let last = self.checkpoints.last();
        Error::NonFinite {
            term,
            value,
            epoch,
            step,
            checkpoint: if last.exists() {
                last.display().to_string()
            } else {
                "none (no epoch finished)".into()
            },
        }
    }

    /// The epoch's checkpoints (`epoch_<n>` and `last` first, so that a failing validation
    /// loses no training), validation, `model_best` if it improved, and the epoch's log line.
    fn finish_epoch(&mut self, epoch: usize, sums: &LossSums) -> Result<()> {
        let frames = self.cfg.recalibrate_batch_norm_frames;
        if frames > 0 {
            recalibrate_batch_norm(&self.model, &*self.train_set, frames)?;
        }
        let mut state = RunState {
            epoch: epoch as u64 + 1,
            step: self.step,
            dropout_calls: self.model.dropout().calls(),
            seconds: self.prior_seconds + self.started.elapsed().as_secs_f64(),
            best_metric: self.best,
            config: self.cfg.clone(),
        };
        self.checkpoints
            .save_epoch(&self.model, &self.optimizer, &state)?;
        // Validation IoU, with the ground-only IoU and the prediction's spread across frames
        // beside it, so that a collapse to a positional prior shows while it happens.
        let (value, validation) = match (&self.val_set, self.metric) {
            (Some(val), SelectionMetric::Iou) => {
                let cfg = EvalConfig {
                    baselines: false,
                    frame_statistics: self.cfg.frame_statistics,
                    skip_bad_frames: self.cfg.data.skip_bad_frames,
                    ..EvalConfig::default()
                };
                let report = evaluate(&self.model, val, &cfg, self.quiet)?;
                self.record_skipped(&self.cfg.data.val_split, &report.skipped)?;
                let record = json!({
                    "iou": report.scores.iou, "ground_iou": report.ground_scores.iou,
                    "frame_statistics": self.cfg.frame_statistics,
                    "other_normalisation_iou": report.other_normalisation.all.iou,
                    "prediction_std": report.dependence.prediction_std,
                    "zero_input_mean_abs_diff": report.dependence.zero_input_mean_abs_diff,
                });
                (report.scores.iou, Some(record))
            }
            (Some(val), SelectionMetric::ValidationLoss) => {
                let cfg = ValidationLossConfig {
                    weights: self.cfg.loss,
                    frame_statistics: self.cfg.frame_statistics,
                    seed: self.cfg.seed,
                    epoch,
                    skip_bad_frames: self.cfg.data.skip_bad_frames,
                };
                let measured = validation_loss(&self.model, val, &cfg)?;
                self.record_skipped(&self.cfg.data.val_split, &measured.skipped)?;
                let record = json!({
                    "loss": measured.mean, "frames": measured.frames,
                    "frame_statistics": self.cfg.frame_statistics,
                });
                (measured.mean.total, Some(record))
            }
            _ => (sums.mean().total, None),
        };
        if self.metric.improves(value, self.best) {
            self.best = Some(value);
            state.best_metric = self.best;
            self.checkpoints.save_best(&self.model, &state)?;
            self.checkpoints
                .save_last(&self.model, &self.optimizer, &state)?;
        }
        let mean = sums.mean();
        self.log.write(&json!({
            "kind": "epoch", "epoch": epoch, "steps": sums.count,
            "mean_loss": mean,
            "metric": self.metric, "value": value, "best": self.best, "validation": validation,
        }))?;
        if !self.quiet {
            let extra = match (self.metric, validation) {
                (SelectionMetric::Iou, Some(v)) => format!(
                    " (ground {:.4}, prediction std {:.4})",
                    v["ground_iou"].as_f64().unwrap_or(f64::NAN),
                    v["prediction_std"].as_f64().unwrap_or(f64::NAN)
                ),
                (_, Some(v)) => format!(" ({} frames)", v["frames"]),
                (_, None) => String::new(),
            };
            eprintln!(
                "epoch {}: mean loss {:.4}, validation {} {value:.4}{extra}",
                epoch + 1,
                mean.total,
                self.metric
            );
        }
        Ok(())
    }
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
