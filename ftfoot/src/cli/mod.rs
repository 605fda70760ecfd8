//! The learning subcommands of the `ftfoot` binary (train, eval, predict, experiment): their arguments and
//! what they run. Every path and seed can be set; a TOML config gives the rest, with the
//! reference's defaults for whatever it leaves out.

use std::path::PathBuf;

pub mod benchmark;
pub mod experiment;
pub mod plan;
pub mod planning;

use clap::Args;
use serde_json::json;

use crate::data::{DataConfig, FootprintHeights, SkippedFrame, Source};
use crate::error::{Error, Result};
use crate::eval::figure::frames_figure;
use crate::eval::metrics::FreespaceScores;
use crate::eval::plot::{precision_recall_png, Curve, Marker};
use crate::eval::predict::predict_to_pngs;
use crate::eval::run::{evaluate, EvalConfig, Scores};
use crate::eval::scoring::Scoring;
use crate::model::Variant;
use crate::train::checkpointing::{load_trained, SKIPPED_FRAMES_FILE};
use crate::train::{train, Preset, TrainConfig};

#[derive(Args)]
pub struct TrainArgs {
    /// TOML config (see `--print-config` for every key and its default).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// The reference's protocol for a dataset: `rellis` or `orfd` (loss weights, epochs,
    /// schedule, splits, frame windows, validation and model selection, size, depth
    /// scaling). Order, last wins: defaults, preset, the TOML's keys, these flags.
    #[arg(long)]
    pub preset: Option<Preset>,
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
    /// Continue from <out>/last.safetensors (the config's learning rate and weight decay
    /// apply).
    #[arg(long, conflicts_with = "force")]
    pub resume: bool,
    /// Replace a run already in the output folder (its files are removed first).
    #[arg(long)]
    pub force: bool,
    /// Leave out frames that fail to open or load, and list them in
    /// <out>/skipped_frames.txt, instead of stopping at the first.
    #[arg(long)]
    pub skip_bad_frames: bool,
    /// Log every module's gradient norm at every step.
    #[arg(long)]
    pub log_grad_norms: bool,
    /// Validate (choose model_best) with each frame's own batch-norm statistics instead of
    /// the running ones.
    #[arg(long)]
    pub frame_statistics: bool,
    /// Before each epoch's checkpoint, measure the running batch-norm statistics over this
    /// many training frames instead of keeping the momentum average (0: off, the reference).
    #[arg(long)]
    pub recalibrate_batch_norm: Option<usize>,
    /// Probability of replacing a training sample by a zoom into its upper part (the horizon
    /// lower, as looking up a crest); 0 (the reference) by default.
    #[arg(long)]
    pub look_up: Option<f64>,
    /// ORFD footprint height: `flat` (the reference's plane 1.25 m below the LiDAR) or
    /// `poses` (1.25 m below each future pose, for hilly ground).
    #[arg(long)]
    pub footprint_heights: Option<String>,
}

impl TrainArgs {
    pub fn config(&self) -> Result<TrainConfig> {
        let mut cfg = TrainConfig::load(self.config.as_deref(), self.preset)?;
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
        if let Some(v) = self.look_up {
            cfg.look_up_probability = v;
        }
        if let Some(v) = self.recalibrate_batch_norm {
            cfg.recalibrate_batch_norm_frames = v;
        }
        if let Some(v) = self.max_frames {
            cfg.data.max_frames = v;
        }
        if let Some(v) = &self.footprint_heights {
            cfg.data.footprint_heights = match v.as_str() {
                "flat" => FootprintHeights::Flat,
                "poses" => FootprintHeights::Poses,
                _ => {
                    return Err(Error::Config(format!(
                        "--footprint-heights {v:?}: flat or poses"
                    )))
                }
            };
        }
        cfg.resume |= self.resume;
        cfg.force |= self.force;
        cfg.data.skip_bad_frames |= self.skip_bad_frames;
        cfg.frame_statistics |= self.frame_statistics;
        cfg.log_gradient_norms |= self.log_grad_norms;
        Ok(cfg)
    }
}

fn parse_variant(v: &str) -> Result<Variant> {
    Variant::ALL
        .into_iter()
        .find(|known| known.name().eq_ignore_ascii_case(v))
        .ok_or_else(|| Error::UnknownVariant(v.into()))
}

pub fn run_train(a: &TrainArgs) -> Result<()> {
    let cfg = a.config()?;
    let text = toml::to_string_pretty(&cfg)?;
    if a.print_config {
        println!("{text}");
        return Ok(());
    }
    eprintln!("{text}");
    let summary = train(&cfg, false)?;
    eprintln!(
        "trained {} epochs, {} steps in {:.0} s; best validation {}: {}",
        summary.epochs_done,
        summary.steps,
        summary.seconds,
        summary.metric,
        summary
            .best_metric
            .map_or("-".into(), |v| format!("{v:.4}")),
    );
    let skipped: Vec<String> = summary
        .skipped_frames
        .iter()
        .map(|(split, f)| format!("{split}/{}", f.name))
        .collect();
    if !skipped.is_empty() {
        eprintln!(
            "{}",
            skipped_summary(&skipped, &cfg.out.join(SKIPPED_FRAMES_FILE))
        );
    }
    Ok(())
}

/// "skipped N bad frames (a, b, c, ...); see <report>".
fn skipped_summary(names: &[String], report: &std::path::Path) -> String {
    const SHOWN: usize = 5;
    let more = if names.len() > SHOWN { ", ..." } else { "" };
    format!(
        "skipped {} bad frames ({}{more}); see {}",
        names.len(),
        names[..names.len().min(SHOWN)].join(", "),
        report.display()
    )
}

/// Creates `dir` and checks that a file can be written into it, before a long run that
/// would only then find out.
pub(crate) fn writable_folder(dir: &std::path::Path) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(Error::io("create", dir))?;
    let probe = dir.join(".ftfoot-write-check");
    std::fs::write(&probe, b"").map_err(Error::io("write into", dir))?;
    std::fs::remove_file(&probe).map_err(Error::io("remove", &probe))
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
    /// `threshold` (P > --threshold, the default) or `reference-offline` (the authors'
    /// offline script: only P = 1.0 at the network's output size counts, to compare with the
    /// paper's printed numbers).
    #[arg(long, default_value = "threshold")]
    pub scoring: Scoring,
    /// Slope limit of the geometry baseline, degrees (the platform's own; 25 = Warthog,
    /// 30 = ATV, 20 = small UGV).
    #[arg(long, default_value_t = 25.0)]
    pub max_slope_deg: f64,
    /// Normalise each frame with its own batch-norm statistics (default: as the checkpoint's
    /// training run validated; the reference uses the running statistics).
    #[arg(long)]
    pub frame_statistics: Option<bool>,
    /// Also draw this many frames (RGB, footprint, prediction, ground truth) to frames.png.
    #[arg(long, default_value_t = 0)]
    pub figure_frames: usize,
    /// Leave out frames that fail to load (named in the output) instead of stopping.
    #[arg(long)]
    pub skip_bad_frames: bool,
    /// Where scores.json, sweep.csv and pr_curve.png go.
    #[arg(long)]
    pub out: PathBuf,
}

fn data_for(cfg: &TrainConfig, root: &Option<PathBuf>) -> DataConfig {
    let mut d = cfg.data.clone();
    if let Some(r) = root {
        d.root = r.clone();
    }
    d
}

pub fn run_eval(a: &EvalArgs) -> Result<()> {
    if !(0.0..=1.0).contains(&a.threshold) {
        return Err(Error::Config(format!(
            "--threshold must be in [0, 1], got {}",
            a.threshold
        )));
    }
    if !(a.max_slope_deg.is_finite() && (0.0..=90.0).contains(&a.max_slope_deg)) {
        return Err(Error::Config(format!(
            "--max-slope-deg must be in [0, 90], got {}",
            a.max_slope_deg
        )));
    }
    writable_folder(&a.out)?;
    let (model, cfg) = load_trained(&a.checkpoint)?;
    let mut data = data_for(&cfg, &a.data);
    data.skip_bad_frames = a.skip_bad_frames;
    let split = Source::open(&data, &a.split, false)?;
    let ecfg = EvalConfig {
        threshold: a.threshold,
        scoring: a.scoring,
        max_slope_deg: a.max_slope_deg,
        frame_statistics: a.frame_statistics.unwrap_or(cfg.frame_statistics),
        skip_bad_frames: a.skip_bad_frames,
        ..EvalConfig::default()
    };
    let report = evaluate(&model, &split, &ecfg, false)?;
    let skipped: Vec<&SkippedFrame> = split
        .skipped_at_open()
        .iter()
        .chain(&report.skipped)
        .collect();
    let scores = json!({
        "frames": report.frames, "threshold": a.threshold, "scoring": a.scoring,
        "model": Scores { all: report.scores, ground: report.ground_scores },
        "confusion": report.confusion, "input_dependence": report.dependence,
        "model_by_range": report.by_range,
        "frame_statistics": ecfg.frame_statistics,
        "model_other_normalisation": report.other_normalisation,
        "baselines": report.baselines, "max_slope_deg": a.max_slope_deg,
        "median_forward_ms": report.median_forward_ms,
        "skipped_frames": skipped.iter().map(|f| json!({"frame": f.name, "error": f.error})).collect::<Vec<_>>(),
    });
    let pretty = serde_json::to_string_pretty(&scores)?;
    let write = |name: &str, text: &str| {
        let path = a.out.join(name);
        std::fs::write(&path, text).map_err(Error::io("write", path))
    };
    write("scores.json", &pretty)?;
    write("sweep.csv", &report.sweep.to_csv())?;
    let swept = report.sweep.pr_points();
    let at = |s: &FreespaceScores| (s.recall, s.precision);
    let operating = match a.scoring {
        Scoring::Threshold => format!("model at P > {}", a.threshold),
        Scoring::ReferenceOffline => "model, reference-offline scoring".to_string(),
    };
    let mut markers = vec![Marker {
        label: &operating,
        point: at(&report.scores),
    }];
    if let Some(b) = &report.baselines {
        for (label, s) in [
            ("footprint mask", &b.footprint.all),
            ("geometry", &b.geometry.all),
            ("row-only oracle", &b.row_oracle.all),
            ("all traversable", &b.all_traversable.all),
        ] {
            markers.push(Marker {
                label,
                point: at(s),
            });
        }
    }
    let curve = Curve {
        label: "model, threshold swept",
        points: swept,
    };
    precision_recall_png(&[curve], &markers, &a.out.join("pr_curve.png"))?;
    match a.scoring {
        Scoring::Threshold => println!("frames {}  (threshold {})", report.frames, a.threshold),
        Scoring::ReferenceOffline => println!(
            "frames {}  (reference-offline scoring: traversable only where P = 1.0)",
            report.frames
        ),
    }
    println!(
        "{:<24} {:>8} {:>9} {:>8} {:>8} {:>8} {:>10}",
        "", "acc", "precision", "recall", "F", "IoU", "ground IoU"
    );
    let model_scores = Scores {
        all: report.scores,
        ground: report.ground_scores,
    };
    let (this, other) = if ecfg.frame_statistics {
        ("model (frame BN stats)", "model (running BN stats)")
    } else {
        ("model (running BN stats)", "model (frame BN stats)")
    };
    let mut rows = vec![(this, model_scores), (other, report.other_normalisation)];
    if let Some(b) = &report.baselines {
        rows.extend([
            ("baseline: footprint", b.footprint),
            ("baseline: geometry", b.geometry),
            ("baseline: row-only oracle", b.row_oracle),
            ("all traversable", b.all_traversable),
        ]);
    }
    for (name, Scores { all: s, ground }) in rows {
        println!(
            "{name:<24} {:>8.4} {:>9.4} {:>8.4} {:>8.4} {:>8.4} {:>10.4}",
            s.accuracy, s.precision, s.recall, s.f_score, s.iou, ground.iou
        );
    }
    if report
        .baselines
        .as_ref()
        .is_some_and(|b| b.footprint_frames == 0)
    {
        println!(
            "(no frame of this split has a footprint, no pose files: the footprint row is empty)"
        );
    }
    let d = report.dependence;
    println!(
        "prediction std across frames {:.4}; all-zero input vs frames: mean |dP| {:.4}, max {:.4}",
        d.prediction_std, d.zero_input_mean_abs_diff, d.zero_input_max_abs_diff
    );
    if !report.by_range.is_empty() {
        println!("the model on the ground by LiDAR range (pixels with a return):");
        for b in &report.by_range {
            let band = match b.to_m {
                Some(to) => format!("{:.0}-{:.0} m", b.from_m, to),
                None => format!(">= {:.0} m", b.from_m),
            };
            let c = b.confusion;
            println!(
                "  {band:<8} {:>9} px, {:>4.1}% not traversable: obstacles found {:.2}, traversable found {:.2}",
                c.total(),
                100.0 * (c.true_neg + c.false_pos) as f64 / c.total().max(1) as f64,
                b.obstacles_found,
                b.traversable_found
            );
        }
    }
    if a.figure_frames > 0 {
        let figure = a.out.join("frames.png");
        let names = frames_figure(
            &model,
            &split,
            a.figure_frames,
            ecfg.frame_statistics,
            &figure,
        )?;
        println!("frames.png shows {}", names.join(", "));
    }
    if !skipped.is_empty() {
        let names: Vec<String> = skipped.iter().map(|f| f.name.clone()).collect();
        println!("{}", skipped_summary(&names, &a.out.join("scores.json")));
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
    /// Normalise each frame with its own batch-norm statistics (default: as the checkpoint's
    /// training run validated).
    #[arg(long)]
    pub frame_statistics: Option<bool>,
    #[arg(long)]
    pub out: PathBuf,
}

pub fn run_predict(a: &PredictArgs) -> Result<()> {
    writable_folder(&a.out)?;
    let (model, cfg) = load_trained(&a.checkpoint)?;
    let split = Source::open(&data_for(&cfg, &a.data), &a.split, false)?;
    let by_frame = a.frame_statistics.unwrap_or(cfg.frame_statistics);
    let s = predict_to_pngs(&model, &split, &a.out, a.max_frames, by_frame)?;
    println!(
        "wrote {} frames to {}; median forward {:.1} ms/frame",
        s.frames,
        a.out.display(),
        s.median_forward_ms
    );
    Ok(())
}
