//! The learning subcommands of the `ftfoot` binary (train, eval, predict): their arguments and
//! what they run. Every path and seed can be set; a TOML config gives the rest, with the
//! reference's defaults for whatever it leaves out.

use std::path::{Path, PathBuf};

use clap::Args;
use layers::checkpoint;
use serde_json::json;

use crate::eval::plot::precision_recall_png;
use crate::eval::predict::predict_to_pngs;
use crate::eval::run::{evaluate, EvalConfig};
use crate::model::{FtFoot, Variant};
use crate::train::source::{DataConfig, Source};
use crate::train::{train, TrainConfig, TrainError};

#[derive(Args)]
pub struct TrainArgs {
    /// TOML config (see `--print-config` for every key and its default).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Print the effective config as TOML and exit.
    #[arg(long)]
    pub print_config: bool,
    /// Dataset root (ORFD layout with Final_Dataset/, or RELLIS-3D sequences).
    #[arg(long)]
    pub data: Option<PathBuf>,
    /// Output folder for checkpoints, the log and the config.
    #[arg(long)]
    pub out: Option<PathBuf>,
    #[arg(long)]
    pub epochs: Option<usize>,
    /// Sample height and width (the reference uses 360 x 640).
    #[arg(long)]
    pub height: Option<usize>,
    #[arg(long)]
    pub width: Option<usize>,
    #[arg(long)]
    pub seed: Option<u64>,
    /// GFL4 (default), GUIDE4 or STANDARD4.
    #[arg(long)]
    pub variant: Option<String>,
    /// Stop after this many minutes (a checkpoint is written first).
    #[arg(long)]
    pub time_budget_min: Option<f64>,
    /// At most this many steps per epoch.
    #[arg(long)]
    pub max_steps_per_epoch: Option<usize>,
    /// At most this many frames per split.
    #[arg(long)]
    pub max_frames: Option<usize>,
    /// Continue from <out>/last.safetensors.
    #[arg(long)]
    pub resume: bool,
    /// Log every module's gradient norm at every step.
    #[arg(long)]
    pub log_grad_norms: bool,
}

impl TrainArgs {
    pub fn config(&self) -> Result<TrainConfig, String> {
        let mut cfg = match &self.config {
            Some(p) => {
                let text =
                    std::fs::read_to_string(p).map_err(|e| format!("{}: {e}", p.display()))?;
                toml::from_str(&text).map_err(|e| format!("{}: {e}", p.display()))?
            }
            None => TrainConfig::default(),
        };
        if let Some(v) = &self.data {
            cfg.data.root = v.clone();
        }
        if let Some(v) = &self.out {
            cfg.out = v.clone();
        }
        if let Some(v) = self.epochs {
            cfg.epochs = v;
        }
        if let Some(v) = self.height {
            cfg.data.height = v;
        }
        if let Some(v) = self.width {
            cfg.data.width = v;
        }
        if let Some(v) = self.seed {
            cfg.seed = v;
            cfg.model.seed = v;
        }
        if let Some(v) = &self.variant {
            cfg.model.variant = parse_variant(v)?;
        }
        if let Some(v) = self.time_budget_min {
            cfg.time_budget_minutes = v;
        }
        if let Some(v) = self.max_steps_per_epoch {
            cfg.max_steps_per_epoch = v;
        }
        if let Some(v) = self.max_frames {
            cfg.data.max_frames = v;
        }
        cfg.resume |= self.resume;
        cfg.log_gradient_norms |= self.log_grad_norms;
        Ok(cfg)
    }
}

fn parse_variant(v: &str) -> Result<Variant, String> {
    match v.to_ascii_uppercase().as_str() {
        "GFL4" => Ok(Variant::Gfl4),
        "GUIDE4" => Ok(Variant::Guide4),
        "STANDARD4" => Ok(Variant::Standard4),
        _ => Err(format!("unknown variant {v:?}: GFL4, GUIDE4 or STANDARD4")),
    }
}

pub fn run_train(a: &TrainArgs) -> Result<(), String> {
    let cfg = a.config()?;
    let text = toml::to_string_pretty(&cfg).map_err(|e| e.to_string())?;
    if a.print_config {
        println!("{text}");
        return Ok(());
    }
    eprintln!("{text}");
    let summary = train(&cfg, false).map_err(|e| e.to_string())?;
    eprintln!(
        "trained {} epochs, {} steps in {:.0} s; best validation {}: {}; skipped frames: {}",
        summary.epochs_done,
        summary.steps,
        summary.seconds,
        summary.metric,
        summary
            .best_metric
            .map_or("-".into(), |v| format!("{v:.4}")),
        summary.skipped_frames
    );
    Ok(())
}

#[derive(Args)]
pub struct EvalArgs {
    /// A checkpoint written by `ftfoot train` (its saved config gives model and sizes).
    #[arg(long)]
    pub checkpoint: PathBuf,
    /// Dataset root; defaults to the one the checkpoint was trained on.
    #[arg(long)]
    pub data: Option<PathBuf>,
    /// Split with freespace ground truth.
    #[arg(long, default_value = "validation")]
    pub split: String,
    /// Threshold on P(traversable) (0.5 = argmax, as the reference validates).
    #[arg(long, default_value_t = 0.5)]
    pub threshold: f64,
    /// Where scores.json, sweep.csv and pr_curve.png go.
    #[arg(long)]
    pub out: PathBuf,
}

/// The model and data config saved in a checkpoint by `ftfoot train`.
pub fn load_trained(path: &Path) -> Result<(FtFoot<f32>, TrainConfig), String> {
    let meta = checkpoint::read_meta(path).map_err(|e| e.to_string())?;
    let cfg: TrainConfig = match meta.extra.get("config") {
        Some(s) => {
            serde_json::from_str(s).map_err(|e| format!("{}: config: {e}", path.display()))?
        }
        None => TrainConfig::default(),
    };
    let model = FtFoot::<f32>::new(cfg.model).map_err(|e| e.to_string())?;
    checkpoint::load(path, &model, None).map_err(|e| e.to_string())?;
    Ok((model, cfg))
}

fn data_for(cfg: &TrainConfig, root: &Option<PathBuf>) -> DataConfig {
    let mut d = cfg.data.clone();
    if let Some(r) = root {
        d.root = r.clone();
    }
    d
}

pub fn run_eval(a: &EvalArgs) -> Result<(), String> {
    let (model, cfg) = load_trained(&a.checkpoint)?;
    let split =
        Source::open(&data_for(&cfg, &a.data), &a.split, false).map_err(|e| e.to_string())?;
    let ecfg = EvalConfig {
        threshold: a.threshold,
        ..EvalConfig::default()
    };
    let report = evaluate(&model, &split, &ecfg, false).map_err(|e: TrainError| e.to_string())?;
    std::fs::create_dir_all(&a.out).map_err(|e| e.to_string())?;
    let scores = json!({
        "frames": report.frames, "threshold": a.threshold,
        "model": report.scores, "confusion": report.confusion,
        "baselines": report.baselines, "median_forward_ms": report.median_forward_ms,
    });
    let pretty = serde_json::to_string_pretty(&scores).map_err(|e| e.to_string())?;
    std::fs::write(a.out.join("scores.json"), &pretty).map_err(|e| e.to_string())?;
    std::fs::write(a.out.join("sweep.csv"), report.sweep.to_csv()).map_err(|e| e.to_string())?;
    let points: Vec<(f64, f64)> = report
        .sweep
        .rows()
        .map(|(_, _, s)| (s.recall, s.precision))
        .collect();
    precision_recall_png(&points, &a.out.join("pr_curve.png")).map_err(|e| e.to_string())?;
    println!("frames {}  (threshold {})", report.frames, a.threshold);
    println!(
        "{:<22} {:>8} {:>9} {:>8} {:>8} {:>8}",
        "", "acc", "precision", "recall", "F", "IoU"
    );
    for (name, s) in [
        ("model", report.scores),
        ("baseline: footprint", report.baselines.footprint),
        ("baseline: geometry", report.baselines.geometry),
        ("all traversable", report.baselines.all_traversable),
    ] {
        println!(
            "{name:<22} {:>8.4} {:>9.4} {:>8.4} {:>8.4} {:>8.4}",
            s.accuracy, s.precision, s.recall, s.f_score, s.iou
        );
    }
    println!(
        "median forward {:.1} ms/frame; wrote {}",
        report.median_forward_ms,
        a.out.display()
    );
    Ok(())
}

#[derive(Args)]
pub struct PredictArgs {
    #[arg(long)]
    pub checkpoint: PathBuf,
    #[arg(long)]
    pub data: Option<PathBuf>,
    #[arg(long, default_value = "testing")]
    pub split: String,
    /// At most this many frames (0 = all).
    #[arg(long, default_value_t = 0)]
    pub max_frames: usize,
    #[arg(long)]
    pub out: PathBuf,
}

pub fn run_predict(a: &PredictArgs) -> Result<(), String> {
    let (model, cfg) = load_trained(&a.checkpoint)?;
    let split =
        Source::open(&data_for(&cfg, &a.data), &a.split, false).map_err(|e| e.to_string())?;
    let s = predict_to_pngs(&model, &split, &a.out, a.max_frames).map_err(|e| e.to_string())?;
    println!(
        "wrote {} frames to {}; median forward {:.1} ms/frame",
        s.frames,
        a.out.display(),
        s.median_forward_ms
    );
    Ok(())
}
