//! A short training run on a tiny procedural world: step and epoch logs, checkpoints, exact
//! reproducibility from the seed, and a resume that continues where the run stopped.

use std::path::{Path, PathBuf};

use ftfoot::data::DataConfig;
use ftfoot::train::{train, SelectionMetric, TrainConfig};
use ftfoot::world::{generate, GenerateConfig, Layout};

fn world(root: &Path) {
    for (split, seed, frames) in [("training", 5, 24), ("validation", 6, 8)] {
        let mut cfg = GenerateConfig::small(Layout::Orfd, frames, seed, 60.0);
        cfg.split = split.into();
        generate(&cfg, root, &|_| {}).unwrap();
    }
}

fn config(root: &Path, out: PathBuf) -> TrainConfig {
    TrainConfig {
        data: DataConfig {
            root: root.to_path_buf(),
            height: 48,
            width: 80,
            ..DataConfig::default()
        },
        epochs: 2,
        max_steps_per_epoch: 2,
        out,
        log_gradient_norms: true,
        ..TrainConfig::default()
    }
}

fn step_losses(out: &Path) -> Vec<String> {
    std::fs::read_to_string(out.join("log.jsonl"))
        .unwrap()
        .lines()
        .filter(|l| l.contains("\"kind\":\"step\""))
        .map(|l| {
            let v: serde_json::Value = serde_json::from_str(l).unwrap();
            v["loss"].to_string()
        })
        .collect()
}

#[test]
fn a_short_run_logs_checkpoints_reproduces_and_resumes() {
    let base = std::env::temp_dir().join(format!("ftfoot-train-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&base);
    let root = base.join("world");
    world(&root);

    let a = config(&root, base.join("a"));
    let summary = train(&a, true).unwrap();
    assert_eq!((summary.epochs_done, summary.steps), (2, 4));
    assert_eq!(summary.metric, SelectionMetric::Iou);
    let iou = summary.best_metric.unwrap();
    assert!((0.0..=1.0).contains(&iou));
    for f in [
        "config.toml",
        "last.safetensors",
        "epoch_1.safetensors",
        "epoch_2.safetensors",
        "model_best.safetensors",
    ] {
        assert!(a.out.join(f).exists(), "{f} missing");
    }
    let log = std::fs::read_to_string(a.out.join("log.jsonl")).unwrap();
    assert_eq!(
        log.lines()
            .filter(|l| l.contains("\"kind\":\"epoch\""))
            .count(),
        2
    );
    assert!(log.contains("grad_norms") && log.contains("guide1"));
    // Each step logs the gradients' total norm: the modules' norms taken together.
    for line in log.lines().filter(|l| l.contains("\"kind\":\"step\"")) {
        let v: serde_json::Value = serde_json::from_str(line).unwrap();
        let total = v["grad_norm"].as_f64().unwrap();
        let modules = v["grad_norms"].as_object().unwrap().values();
        let by_module = modules.map(|n| n.as_f64().unwrap().powi(2)).sum::<f64>();
        assert!(
            total > 0.0 && (total - by_module.sqrt()).abs() <= 1e-9 * total,
            "{total} against {}",
            by_module.sqrt()
        );
    }

    // Same seed and data: the same loss curve.
    let b = config(&root, base.join("b"));
    train(&b, true).unwrap();
    assert_eq!(step_losses(&a.out), step_losses(&b.out));

    // Resuming run b for one more epoch equals running three epochs at once.
    let resumed = TrainConfig {
        epochs: 3,
        resume: true,
        ..b.clone()
    };
    let r = train(&resumed, true).unwrap();
    assert_eq!((r.epochs_done, r.steps), (3, 6));
    let straight = TrainConfig {
        epochs: 3,
        ..config(&root, base.join("c"))
    };
    train(&straight, true).unwrap();
    assert_eq!(step_losses(&b.out), step_losses(&straight.out));

    // Clipped to a tiny norm: the first step (same weights) loses the same, the later ones
    // (other updates) do not.
    let mut clipped = config(&root, base.join("e"));
    clipped.optim.clip_grad_norm = Some(1e-3);
    train(&clipped, true).unwrap();
    let (plain, small) = (step_losses(&a.out), step_losses(&clipped.out));
    assert_eq!(plain[0], small[0]);
    assert_ne!(plain[1..], small[1..]);

    // A config that cannot work is refused before anything runs.
    let bad = TrainConfig {
        batch_size: 0,
        ..config(&root, base.join("d"))
    };
    assert!(train(&bad, true).is_err());
    std::fs::remove_dir_all(&base).unwrap();
}
