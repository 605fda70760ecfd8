//! Evaluation of a model on a split with freespace ground truth, as the reference validates
//! (softmax, bilinear upsampling with align_corners to the ground truth's size, P > threshold),
//! with a threshold sweep and two baselines scored by the same confusion matrix:
//! the footprint mask itself, and a geometry-only rule on the ground-truth normals.

use std::time::Instant;

use autograd::{Float, Tape, Tensor};
use indicatif::ProgressBar;
use layers::Module;
use serde::Serialize;

use crate::data::{FrameSource, Sample, Source};
use crate::error::Result;
use crate::eval::metrics::{Confusion, FreespaceScores, ThresholdSweep};
use crate::model::FtFoot;

#[derive(Clone, Debug)]
pub struct EvalConfig {
    /// Threshold on P(traversable); 0.5 is the reference's argmax.
    pub threshold: f64,
    /// Steps of the threshold sweep over [0, 1].
    pub sweep_steps: usize,
    /// Geometry baseline: traversable where the ground-truth normal's row component is at
    /// least this (surfaces facing up rather than towards the camera).
    pub geometry_min_up: f64,
}

impl Default for EvalConfig {
    fn default() -> Self {
        EvalConfig {
            threshold: 0.5,
            sweep_steps: 20,
            geometry_min_up: 0.5,
        }
    }
}

#[derive(Clone, Debug, Serialize)]
pub struct Baselines {
    pub footprint: FreespaceScores,
    pub geometry: FreespaceScores,
    /// Every pixel called traversable: its IoU is the share of traversable pixels, the floor a
    /// model must clear to show it tells ground from obstacles.
    pub all_traversable: FreespaceScores,
}

#[derive(Clone, Debug)]
pub struct EvalReport {
    pub frames: usize,
    pub confusion: Confusion,
    pub scores: FreespaceScores,
    pub sweep: ThresholdSweep,
    pub baselines: Baselines,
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

/// Scores `model` (in evaluation mode, no gradients) on every frame of `split` that has
/// freespace ground truth.
pub fn evaluate(
    model: &FtFoot<f32>,
    split: &Source,
    cfg: &EvalConfig,
    quiet: bool,
) -> Result<EvalReport> {
    model.eval();
    let tape = Tape::<f32>::new();
    let _no_grad = tape.no_grad();
    let mut confusion = Confusion::default();
    let mut sweep = ThresholdSweep::new(cfg.sweep_steps);
    let (mut foot, mut geo, mut all) = (
        Confusion::default(),
        Confusion::default(),
        Confusion::default(),
    );
    let mut times = Vec::new();
    let bar = if quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(split.len() as u64)
    };
    let mut frames = 0;
    for i in 0..split.len() {
        bar.inc(1);
        let sample = split.load_sample(i, false, 0)?;
        let Some(truth) = sample.freespace.as_ref() else {
            continue;
        };
        let truth_px: Vec<bool> = truth.data.iter().map(|&v| v > 0).collect();
        let rgbd = Tensor::from_vec(sample.rgbd.clone(), &[1, 4, sample.height, sample.width])?;
        let t0 = Instant::now();
        let out = model.forward(&tape, &rgbd)?;
        times.push(t0.elapsed().as_secs_f64() * 1e3);
        let prob = traversable_probability(&out.trav, (truth.height, truth.width))?;
        let predicted: Vec<bool> = prob.iter().map(|&p| p as f64 > cfg.threshold).collect();
        confusion.add(&truth_px, &predicted);
        sweep.add(&truth_px, &prob);
        foot.add(
            &truth_px,
            &nearest_up(
                &footprint_plane(&sample),
                &sample,
                truth.height,
                truth.width,
            ),
        );
        geo.add(
            &truth_px,
            &nearest_up(
                &geometry_plane(&sample, cfg.geometry_min_up),
                &sample,
                truth.height,
                truth.width,
            ),
        );
        all.add(&truth_px, &vec![true; truth_px.len()]);
        frames += 1;
    }
    bar.finish_and_clear();
    model.train();
    if times.len() > 1 {
        times.remove(0);
    }
    times.sort_by(|a, b| a.total_cmp(b));
    Ok(EvalReport {
        frames,
        confusion,
        scores: confusion.scores(),
        sweep,
        baselines: Baselines {
            footprint: foot.scores(),
            geometry: geo.scores(),
            all_traversable: all.scores(),
        },
        median_forward_ms: times.get(times.len() / 2).copied().unwrap_or(0.0),
    })
}

fn footprint_plane(s: &Sample) -> Vec<bool> {
    match &s.footprint {
        Some(f) => f.iter().map(|&v| v > 0).collect(),
        None => vec![false; s.height * s.width],
    }
}

/// Pixels whose ground-truth normal faces up: row component (pointing up = negative rows in
/// image order, after the camera-facing orientation) of magnitude at least `min_up`.
fn geometry_plane(s: &Sample, min_up: f64) -> Vec<bool> {
    let n = s.height * s.width;
    (0..n)
        .map(|p| s.normal_valid[p] > 0 && (s.normals[p] as f64).abs() >= min_up)
        .collect()
}

/// A (sample height x width) plane brought to the ground truth's size by nearest neighbour.
fn nearest_up(plane: &[bool], s: &Sample, h: usize, w: usize) -> Vec<bool> {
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
