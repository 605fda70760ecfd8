//! Evaluation of a model on a split with freespace ground truth, as the reference validates
//! (softmax, bilinear upsampling with align_corners to the ground truth's size, P > threshold),
//! with a threshold sweep, scores over the ground alone (sky and void left out of both sides),
//! two checks that the prediction reads the image (its per-pixel spread across frames, and how
//! far an all-zero input moves it), the ground's decisions per band of LiDAR range, and
//! baselines scored by the same confusion matrices: the footprint mask itself, a geometry rule
//! with the platform's slope limit, every pixel traversable, and the row-only oracle (a
//! horizon line fitted on the split's own truth).

use std::time::Instant;

use autograd::{Float, Tape, Tensor};
use indicatif::ProgressBar;
use serde::Serialize;

use crate::data::{skip_if_bad, FrameSource, Mask, Sample, SkippedFrame, Source};
use crate::error::{Error, Result};
use crate::eval::by_range::{RangeBand, RangeTally};
use crate::eval::geometry::slope_plane;
use crate::eval::metrics::{Confusion, FreespaceScores, ThresholdSweep};
use crate::eval::normalisation::Normalisation;
use crate::eval::row_prior::RowPrior;
use crate::eval::scoring::{reference_offline, Scoring};
use crate::model::FtFoot;

#[derive(Clone, Debug)]
pub struct EvalConfig {
    /// Threshold on P(traversable); 0.5 is the reference's argmax.
    pub threshold: f64,
    /// How the headline scores decide (the threshold, or the reference's offline P = 1.0);
    /// the sweep always thresholds.
    pub scoring: Scoring,
    /// Steps of the threshold sweep over [0, 1].
    pub sweep_steps: usize,
    /// Geometry baseline: traversable where the ground is at most this steep, degrees (the
    /// platform's own limit; 25 is the Warthog's).
    pub max_slope_deg: f64,
    /// Score the baselines too (validation during training does without them).
    pub baselines: bool,
    /// Normalise each frame with its own batch-norm statistics (as training with batch 1
    /// does) instead of the running ones (the reference's `model.eval()`). The model is trained
    /// on per-frame statistics; on the procedural world the running ones, an average over
    /// frames as different as sky-filled and grass-filled views, can turn a good checkpoint
    /// into one that calls almost nothing traversable. The other normalisation is scored too.
    pub frame_statistics: bool,
    /// Leave out (and list) frames that fail to load instead of stopping.
    pub skip_bad_frames: bool,
}

impl Default for EvalConfig {
    fn default() -> Self {
        EvalConfig {
            threshold: 0.5,
            scoring: Scoring::Threshold,
            sweep_steps: 20,
            max_slope_deg: 25.0,
            baselines: true,
            frame_statistics: false,
            skip_bad_frames: false,
        }
    }
}

/// Confusion matrices over every pixel and over the ground only.
#[derive(Clone, Copy, Debug, Default)]
pub struct Tally {
    pub all: Confusion,
    pub ground: Confusion,
}

impl Tally {
    fn add(&mut self, truth: &[bool], predicted: &[bool], ground: &[bool]) {
        self.all.add(truth, predicted);
        self.ground.add_where(truth, predicted, ground);
    }

    pub fn scores(&self) -> Scores {
        Scores {
            all: self.all.scores(),
            ground: self.ground.scores(),
        }
    }
}

/// Scores over every pixel (the reference's) and over the ground only.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct Scores {
    pub all: FreespaceScores,
    pub ground: FreespaceScores,
}

#[derive(Clone, Debug, Serialize)]
pub struct Baselines {
    pub footprint: Scores,
    /// Frames that had a footprint (0: no pose files, and the footprint row means nothing).
    pub footprint_frames: usize,
    /// Traversable where the metric LiDAR normals are within the slope limit.
    pub geometry: Scores,
    /// Every pixel called traversable: its IoU is the share of traversable pixels, the floor a
    /// model must clear to show it tells ground from obstacles.
    pub all_traversable: Scores,
    /// P(traversable | row) fitted on this split's ground truth, thresholded: the best any
    /// predictor that uses only a pixel's position can do.
    pub row_oracle: Scores,
}

/// Whether the prediction depends on the input.
#[derive(Clone, Copy, Debug, Default, Serialize)]
pub struct InputDependence {
    /// Mean over pixels of the standard deviation of P(traversable) across frames.
    pub prediction_std: f64,
    /// Mean over frames of the mean absolute difference between P(traversable) of the frame
    /// and of an all-zero input.
    pub zero_input_mean_abs_diff: f64,
    /// The largest such difference at any pixel of any frame.
    pub zero_input_max_abs_diff: f64,
}

#[derive(Clone, Debug)]
pub struct EvalReport {
    pub frames: usize,
    pub confusion: Confusion,
    pub scores: FreespaceScores,
    /// The model's scores over the ground only (sky and void excluded from both sides).
    pub ground_scores: FreespaceScores,
    /// The model scored with the other batch-norm normalisation than the headline's.
    pub other_normalisation: Scores,
    pub sweep: ThresholdSweep,
    pub dependence: InputDependence,
    /// The model's decisions on the ground per band of LiDAR range (empty without metric
    /// depth, or when [`EvalConfig::baselines`] is off).
    pub by_range: Vec<RangeBand>,
    /// `None` when [`EvalConfig::baselines`] is off.
    pub baselines: Option<Baselines>,
    /// Frames that failed to load and were left out (`skip_bad_frames`).
    pub skipped: Vec<SkippedFrame>,
    /// Median model forward time per frame, after one warm-up frame.
    pub median_forward_ms: f64,
}

/// P(traversable) of one output, upsampled to `(h, w)` as the reference validates.
pub fn traversable_probability<T: Float>(
    trav: &Tensor<T>,
    (h, w): (usize, usize),
) -> autograd::Result<Vec<f32>> {
    let p = trav.softmax(1)?.narrow(1, 1, 1)?;
    let up = p.resize_bilinear((h, w), true)?;
    Ok(up.data().iter().map(|v| v.to_f64() as f32).collect())
}

/// The traversable decision per pixel at `size` under `cfg.scoring`, and P(traversable) there.
fn decide<T: Float>(
    trav: &Tensor<T>,
    size: (usize, usize),
    cfg: &EvalConfig,
) -> autograd::Result<(Vec<bool>, Vec<f32>)> {
    let prob = traversable_probability(trav, size)?;
    let decided = match cfg.scoring {
        Scoring::Threshold => prob.iter().map(|&p| p as f64 > cfg.threshold).collect(),
        Scoring::ReferenceOffline => {
            let low = trav.softmax(1)?.narrow(1, 1, 1)?;
            let low_size = (low.shape()[2], low.shape()[3]);
            let low: Vec<f32> = low.data().iter().map(|v| v.to_f64() as f32).collect();
            reference_offline(&low, low_size, size)
        }
    };
    Ok((decided, prob))
}

/// Running per-pixel moments of P(traversable), and its distance to the all-zero input's.
#[derive(Default)]
struct Spread {
    sum: Vec<f64>,
    sum_sq: Vec<f64>,
    frames: usize,
    zero_diff_sum: f64,
    zero_diff_max: f64,
}

impl Spread {
    fn add(&mut self, prob: &[f32], zero: &[f32]) {
        if self.sum.is_empty() {
            self.sum = vec![0.0; prob.len()];
            self.sum_sq = vec![0.0; prob.len()];
        }
        if prob.len() != self.sum.len() || zero.len() != prob.len() {
            return; // frames of another size: the spread is over the first size only
        }
        let mut diff = 0.0;
        for (k, (&p, &z)) in prob.iter().zip(zero).enumerate() {
            let p = p as f64;
            self.sum[k] += p;
            self.sum_sq[k] += p * p;
            let d = (p - z as f64).abs();
            diff += d;
            self.zero_diff_max = self.zero_diff_max.max(d);
        }
        self.zero_diff_sum += diff / prob.len().max(1) as f64;
        self.frames += 1;
    }

    fn result(&self) -> InputDependence {
        let n = self.frames.max(1) as f64;
        let stds = self.sum.iter().zip(&self.sum_sq).map(|(&s, &q)| {
            let mean = s / n;
            (q / n - mean * mean).max(0.0).sqrt()
        });
        InputDependence {
            prediction_std: stds.sum::<f64>() / self.sum.len().max(1) as f64,
            zero_input_mean_abs_diff: self.zero_diff_sum / n,
            zero_input_max_abs_diff: self.zero_diff_max,
        }
    }
}

/// Scores `model` (in evaluation mode, no gradients) on every frame of `split` that has
/// freespace ground truth. A split without any such frame, or a threshold outside [0, 1], is
/// an error. The model leaves in training mode with its running statistics as they came,
/// whether or not the evaluation succeeded.
pub fn evaluate(
    model: &FtFoot<f32>,
    split: &Source,
    cfg: &EvalConfig,
    quiet: bool,
) -> Result<EvalReport> {
    if !(0.0..=1.0).contains(&cfg.threshold) {
        return Err(Error::Config(format!(
            "the threshold must be in [0, 1], got {}",
            cfg.threshold
        )));
    }
    let report = score_frames(&Normalisation::new(model), model, split, cfg, quiet)?;
    if report.frames == 0 {
        return Err(Error::Config(format!(
            "no frame with freespace ground truth to score under {} ({} frames, {} skipped)",
            split.root().display(),
            split.len(),
            report.skipped.len()
        )));
    }
    Ok(report)
}

fn score_frames(
    normalisation: &Normalisation,
    model: &FtFoot<f32>,
    split: &Source,
    cfg: &EvalConfig,
    quiet: bool,
) -> Result<EvalReport> {
    let tape = Tape::<f32>::new();
    let _no_grad = tape.no_grad();
    let mut model_tally = Tally::default();
    let mut other_tally = Tally::default();
    let mut sweep = ThresholdSweep::new(cfg.sweep_steps);
    let (mut foot, mut geo, mut all) = (Tally::default(), Tally::default(), Tally::default());
    let mut truths: Vec<(Mask, Vec<bool>)> = Vec::new();
    let mut spread = Spread::default();
    let mut by_range: Option<RangeTally> = None;
    let mut zero: Option<Vec<f32>> = None;
    let mut times = Vec::new();
    let bar = if quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(split.len() as u64)
    };
    let (mut frames, mut skipped, mut footprint_frames) = (0, Vec::new(), 0);
    for i in 0..split.len() {
        bar.inc(1);
        let loaded = split.load_sample(i, false, 0);
        let Some(sample) = skip_if_bad(split, i, loaded, cfg.skip_bad_frames, &mut skipped)? else {
            continue;
        };
        let Some(truth) = sample.freespace.as_ref() else {
            continue;
        };
        let size = (truth.height, truth.width);
        let truth_px: Vec<bool> = truth.data.iter().map(|&v| v > 0).collect();
        let ground: Vec<bool> = match &sample.ground_region {
            Some(g) if g.data.len() == truth_px.len() => g.data.iter().map(|&v| v > 0).collect(),
            _ => vec![true; truth_px.len()],
        };
        let rgbd = Tensor::from_vec(sample.rgbd.clone(), &[1, 4, sample.height, sample.width])?;
        // The other normalisation first, then the headline's for everything else.
        normalisation.by_frame(!cfg.frame_statistics)?;
        let (other, _) = decide(&model.forward(&tape, &rgbd)?.trav, size, cfg)?;
        other_tally.add(&truth_px, &other, &ground);
        normalisation.by_frame(cfg.frame_statistics)?;
        if zero.is_none() {
            let blank = Tensor::zeros(&[1, 4, sample.height, sample.width]);
            zero = Some(traversable_probability(
                &model.forward(&tape, &blank)?.trav,
                size,
            )?);
        }
        let t0 = Instant::now();
        let out = model.forward(&tape, &rgbd)?;
        times.push(t0.elapsed().as_secs_f64() * 1e3);
        let (predicted, prob) = decide(&out.trav, size, cfg)?;
        spread.add(&prob, zero.as_deref().unwrap_or(&[]));
        model_tally.add(&truth_px, &predicted, &ground);
        sweep.add(&truth_px, &prob);
        if cfg.baselines {
            let (h, w) = size;
            let footprint = nearest_up(&footprint_plane(&sample), &sample, h, w);
            foot.add(&truth_px, &footprint, &ground);
            footprint_frames += usize::from(sample.footprint.is_some());
            let geometry = split.metric_geometry(i)?;
            let slope = match &geometry {
                Some(g) => slope_plane(&g.normals, &g.up, cfg.max_slope_deg, h, w)
                    .into_iter()
                    .map(|flat| flat == Some(true))
                    .collect(),
                None => vec![false; h * w],
            };
            geo.add(&truth_px, &slope, &ground);
            if let Some(depth) = geometry.map(|g| g.depth) {
                if depth.metres.len() == truth_px.len() {
                    let tally = by_range.get_or_insert_with(RangeTally::default);
                    tally.add(&truth_px, &predicted, &ground, &depth.metres);
                }
            }
            all.add(&truth_px, &vec![true; truth_px.len()], &ground);
            truths.push((truth.clone(), ground));
        }
        frames += 1;
    }
    bar.finish_and_clear();
    if times.len() > 1 {
        times.remove(0);
    }
    times.sort_by(|a, b| a.total_cmp(b));
    let baselines = if cfg.baselines {
        Some(Baselines {
            footprint: foot.scores(),
            footprint_frames,
            geometry: geo.scores(),
            all_traversable: all.scores(),
            row_oracle: row_oracle(&truths)?.scores(),
        })
    } else {
        None
    };
    Ok(EvalReport {
        frames,
        confusion: model_tally.all,
        scores: model_tally.all.scores(),
        ground_scores: model_tally.ground.scores(),
        other_normalisation: other_tally.scores(),
        sweep,
        dependence: spread.result(),
        by_range: by_range.map(|t| t.bands()).unwrap_or_default(),
        baselines,
        median_forward_ms: times.get(times.len() / 2).copied().unwrap_or(0.0),
        skipped,
    })
}

/// The row-only oracle fitted on `truths` and scored on them; an empty tally for no frames.
fn row_oracle(truths: &[(Mask, Vec<bool>)]) -> Result<Tally> {
    let mut tally = Tally::default();
    if truths.is_empty() {
        return Ok(tally);
    }
    let prior = RowPrior::fit(truths.iter().map(|(m, _)| (m.height, m.width, &m.data[..])))?;
    for (mask, ground) in truths {
        let truth: Vec<bool> = mask.data.iter().map(|&v| v > 0).collect();
        tally.add(&truth, &prior.predict(mask.width), ground);
    }
    Ok(tally)
}

pub(crate) fn footprint_plane(s: &Sample) -> Vec<bool> {
    match &s.footprint {
        Some(f) => f.iter().map(|&v| v > 0).collect(),
        None => vec![false; s.height * s.width],
    }
}

/// A (sample height x width) plane brought to the ground truth's size by nearest neighbour.
pub(crate) fn nearest_up(plane: &[bool], s: &Sample, h: usize, w: usize) -> Vec<bool> {
    let mut out = Vec::with_capacity(h * w);
    for r in 0..h {
        let sr = (r * s.height / h).min(s.height - 1);
        for c in 0..w {
            let sc = (c * s.width / w).min(s.width - 1);
            out.push(plane[sr * s.width + sc]);
        }
    }
    out
}
