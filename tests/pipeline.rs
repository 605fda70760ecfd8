//! The whole pipeline through the public API, at a tiny size: generate a procedural world,
//! train GFL4 a few steps from its footprints, load the best checkpoint, evaluate it against
//! the world's ground truth and write its predictions.

use std::path::{Path, PathBuf};

use ftfoot::data::{DataConfig, FrameSource, Source};
use ftfoot::eval::figure::frames_figure;
use ftfoot::eval::predict::predict_to_pngs;
use ftfoot::eval::run::{evaluate, EvalConfig};
use ftfoot::train::checkpointing::load_trained;
use ftfoot::train::{train, TrainConfig};
use ftfoot::world::{generate, GenerateConfig, Layout};

/// A fresh folder under the system temp dir, removed when dropped.
struct Scratch(PathBuf);

impl Scratch {
    fn new(label: &str) -> Self {
        let dir = std::env::temp_dir().join(format!("footprints-{label}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        Scratch(dir)
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

const VALIDATION_FRAMES: usize = 8;

fn tiny_world(root: &Path) {
    for (split, seed, frames) in [("training", 5, 24), ("validation", 6, VALIDATION_FRAMES)] {
        let mut cfg = GenerateConfig::small(Layout::Orfd, frames, seed, 60.0);
        cfg.split = split.into();
        let summary = generate(&cfg, root, &|_| {}).unwrap();
        assert_eq!(summary.frames, frames, "{split}: every frame written");
    }
}

fn data(root: &Path) -> DataConfig {
    DataConfig {
        root: root.to_path_buf(),
        height: 48,
        width: 80,
        ..DataConfig::default()
    }
}

#[test]
fn generate_train_evaluate_predict() {
    let scratch = Scratch::new("pipeline");
    let root = scratch.0.join("world");
    tiny_world(&root);

    // Train: two epochs of three steps, choosing the checkpoint by validation IoU.
    let out = scratch.0.join("train");
    let cfg = TrainConfig {
        data: data(&root),
        epochs: 2,
        max_steps_per_epoch: 3,
        out: out.clone(),
        ..TrainConfig::default()
    };
    let summary = train(&cfg, true).unwrap();
    assert_eq!((summary.epochs_done, summary.steps), (2, 6));
    let best = summary.best_metric.expect("validation IoU measured");
    assert!((0.0..=1.0).contains(&best), "best IoU {best}");

    // The best checkpoint loads with the config it was trained with.
    let (model, trained) = load_trained(&out.join("model_best.safetensors")).unwrap();
    assert_eq!(trained.data.height, 48);

    // Evaluate on the held-out split: every frame has ground truth; the scores are rates.
    let validation = Source::open(&data(&root), "validation", false).unwrap();
    assert_eq!(validation.len(), VALIDATION_FRAMES);
    let report = evaluate(&model, &validation, &EvalConfig::default(), true).unwrap();
    assert_eq!(report.frames, VALIDATION_FRAMES);
    let s = &report.scores;
    for (name, v) in [
        ("accuracy", s.accuracy),
        ("precision", s.precision),
        ("recall", s.recall),
        ("iou", s.iou),
    ] {
        assert!((0.0..=1.0).contains(&v), "{name} = {v}");
    }
    // The checkpoint chosen by validation IoU scores that IoU on the same split.
    assert!(
        (s.iou - best).abs() < 1e-9,
        "eval {} vs training's {best}",
        s.iou
    );
    // Baselines: calling everything traversable finds every traversable pixel, and over the
    // ground alone (the world marks sky) its IoU, the traversable share, is higher.
    let b = report
        .baselines
        .as_ref()
        .expect("baselines are on by default");
    assert_eq!(b.all_traversable.all.recall, 1.0);
    assert!(b.footprint_frames > 0 && b.footprint_frames <= VALIDATION_FRAMES);
    assert!(b.all_traversable.ground.iou > b.all_traversable.all.iou);
    // The row-only oracle, fitted on this split, beats calling everything traversable.
    assert!(b.row_oracle.all.iou >= b.all_traversable.all.iou);
    for v in [
        b.geometry.all.iou,
        b.geometry.ground.iou,
        report.ground_scores.iou,
    ] {
        assert!((0.0..=1.0).contains(&v), "{v}");
    }
    // Scoring with each frame's own batch-norm statistics leaves the running ones as they were.
    let by_frame = EvalConfig {
        frame_statistics: true,
        baselines: false,
        ..EvalConfig::default()
    };
    let framed = evaluate(&model, &validation, &by_frame, true).unwrap();
    assert_eq!(framed.other_normalisation.all, report.scores);
    assert_eq!(framed.scores, report.other_normalisation.all);
    let again = evaluate(&model, &validation, &EvalConfig::default(), true).unwrap();
    assert_eq!(again.scores, report.scores);
    let d = report.dependence;
    assert!((0.0..=0.5).contains(&d.prediction_std), "{d:?}");
    assert!(
        d.zero_input_max_abs_diff >= d.zero_input_mean_abs_diff && d.zero_input_max_abs_diff <= 1.0
    );

    // The figure: four panels per frame under a title band, frames spread over the split.
    let figure = scratch.0.join("frames.png");
    let shown = frames_figure(&model, &validation, 2, true, &figure).unwrap();
    assert_eq!(shown.len(), 2);
    assert_ne!(shown[0], shown[1]);
    let image = image::open(&figure).unwrap();
    assert_eq!(
        (image.width(), image.height()),
        (4 * 80 + 12, ftfoot::eval::figure::HEADER + 2 * 48 + 4)
    );

    // Predict: a probability map and an overlay per frame.
    let pngs = scratch.0.join("predict");
    let predicted = predict_to_pngs(&model, &validation, &pngs, 4, true).unwrap();
    assert_eq!(predicted.frames, 4);
    // Neither drawing nor predicting by each frame's statistics moved the running ones.
    let after = evaluate(&model, &validation, &EvalConfig::default(), true).unwrap();
    assert_eq!(after.scores, report.scores);
    let written = std::fs::read_dir(&pngs).unwrap().count();
    assert_eq!(written, 8, "two PNGs per predicted frame");
    let first = std::fs::read_dir(&pngs)
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| p.to_string_lossy().ends_with("_trav.png"))
        .unwrap();
    let image = image::open(&first).unwrap();
    assert_eq!((image.width(), image.height()), (80, 48));
}
