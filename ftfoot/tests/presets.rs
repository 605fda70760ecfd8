//! The reference's protocol for RELLIS-3D and ORFD (`--preset`): the values each preset sets,
//! the order in which the TOML and the flags override it, RELLIS-3D's frame windows and
//! validation frames on a sequence built from the real sample frame, the validation loss that
//! picks `model_best`, ORFD's validation list, and the two depth rules on the real scan.

mod data_support;

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use clap::Parser;
use data_support::{real_samples, write, TempDir};
use ftfoot::cli::{EvalArgs, TrainArgs};
use ftfoot::data::preprocess::depth::{downscale_sparse, project_depth};
use ftfoot::data::{
    Collision, DataConfig, DatasetLayout, DepthScale, FrameSource, LidarPoint, Source,
};
use ftfoot::eval::scoring::Scoring;
use ftfoot::formats::calib::rellis::read_rellis_calibration;
use ftfoot::formats::kitti_scan::read_scan;
use ftfoot::formats::pinhole::project_homogeneous;
use ftfoot::loss::LossWeights;
use ftfoot::model::{FtFoot, ModelConfig};
use ftfoot::train::selfsup::min_input_size;
use ftfoot::train::validation_loss::{validation_loss, ValidationLossConfig};
use ftfoot::train::{train, Preset, SelectionMetric, TrainConfig};
use ftfoot::world::{generate, GenerateConfig, Layout};
use nalgebra::Vector3;

#[derive(Parser)]
struct TrainCli {
    #[command(flatten)]
    args: TrainArgs,
}

#[derive(Parser)]
struct EvalCli {
    #[command(flatten)]
    args: EvalArgs,
}

fn train_args(flags: &[&str]) -> TrainArgs {
    let argv = std::iter::once("train").chain(flags.iter().copied());
    TrainCli::try_parse_from(argv).unwrap().args
}

fn rellis_sample(name: &str) -> PathBuf {
    real_samples().join("rellis-3d").join(name)
}

#[test]
fn the_rellis_preset_holds_the_reference_values() {
    let cfg = Preset::Rellis.config();
    assert_eq!(cfg.preset, Some(Preset::Rellis));
    assert_eq!(cfg.loss, LossWeights::RELLIS);
    assert_eq!(
        (cfg.loss.ss, cfg.loss.se, cfg.loss.ce, cfg.loss.sn),
        (1.0, 1.0, 5.0, 1.0)
    );
    assert_eq!((cfg.epochs, cfg.batch_size), (25, 1));
    assert_eq!(cfg.optim.milestones, [5, 10, 20]);
    assert_eq!(
        (cfg.optim.lr, cfg.optim.weight_decay, cfg.optim.gamma),
        (1e-3, 0.05, 0.5)
    );
    let d = &cfg.data;
    assert_eq!(d.layout, DatasetLayout::Rellis);
    assert_eq!(d.train_split, "00000,00001,00002,00003");
    assert_eq!(d.val_split, "00004");
    assert!(d.reference_windows);
    assert_eq!(d.val_frames, 1000);
    assert_eq!((d.height, d.width), (360, 640));
    assert_eq!(d.depth_scale, Some(DepthScale::RELLIS));
    assert_eq!(DepthScale::RELLIS.apply(24.0), 0.5);
    assert_eq!(DepthScale::RELLIS.apply(96.0), 1.0);
    // The z-buffer stays: a deliberate difference (docs/datasets.md).
    assert!(!d.shuffled_depth);
    assert_eq!(cfg.selection, Some(SelectionMetric::ValidationLoss));
    cfg.validate().unwrap();
    let iou = TrainConfig {
        selection: Some(SelectionMetric::Iou),
        ..cfg
    };
    let e = iou.validate().unwrap_err().to_string();
    assert!(e.contains("selection = \"iou\""), "{e}");
}

#[test]
fn the_orfd_preset_holds_the_reference_values() {
    let cfg = Preset::Orfd.config();
    assert_eq!(cfg.loss, LossWeights::ORFD);
    assert_eq!(
        (cfg.loss.ss, cfg.loss.se, cfg.loss.ce, cfg.loss.sn),
        (1.0, 1.0, 1.0, 1.0)
    );
    assert_eq!((cfg.epochs, cfg.batch_size), (50, 1));
    assert_eq!(cfg.optim.milestones, [5, 10, 20]);
    let d = &cfg.data;
    assert_eq!(d.layout, DatasetLayout::Orfd);
    assert_eq!(
        (d.train_split.as_str(), d.val_split.as_str()),
        ("training", "validation")
    );
    assert!(d.val_footprint_frames_only);
    assert!(!d.reference_windows);
    assert_eq!(d.val_frames, 0);
    assert_eq!((d.height, d.width), (360, 640));
    assert_eq!(d.depth_scale, Some(DepthScale::ORFD));
    assert_eq!(DepthScale::ORFD.apply(512.0), 2.0);
    assert_eq!(cfg.selection, Some(SelectionMetric::Iou));
    cfg.validate().unwrap();
    // Without a preset nothing changes: the defaults are ORFD's, selection automatic.
    let plain = TrainConfig::default();
    assert_eq!((plain.preset, plain.selection), (None, None));
    assert!(!plain.data.val_footprint_frames_only && !plain.data.reference_windows);
}

#[test]
fn the_toml_and_the_flags_win_over_the_preset() {
    let dir = TempDir::new("presets-order");
    let path = dir.path().join("run.toml");
    write(
        &path,
        "preset = \"rellis\"\nepochs = 3\n[loss]\nce = 2.0\n[data]\nval_frames = 7\n",
    );
    let cfg = TrainConfig::from_toml_file(&path).unwrap();
    assert_eq!(cfg.preset, Some(Preset::Rellis));
    assert_eq!((cfg.epochs, cfg.loss.ce, cfg.data.val_frames), (3, 2.0, 7));
    // Keys the TOML leaves out keep the preset's, also inside the tables it touches.
    assert_eq!((cfg.loss.ss, cfg.loss.sn), (1.0, 1.0));
    assert_eq!(cfg.data.train_split, "00000,00001,00002,00003");
    assert!(cfg.data.reference_windows);

    // A flag beats the TOML, and --preset beats the TOML's preset (its keys still apply).
    let p = path.to_str().unwrap();
    let args = train_args(&["--config", p, "--epochs", "9", "--preset", "orfd"]);
    let cfg = args.config().unwrap();
    assert_eq!(cfg.preset, Some(Preset::Orfd));
    assert_eq!((cfg.epochs, cfg.loss.ce, cfg.data.val_frames), (9, 2.0, 7));
    assert_eq!(cfg.data.layout, DatasetLayout::Orfd);
    assert_eq!(cfg.selection, Some(SelectionMetric::Iou));

    // --print-config's output reads back as the same config.
    let printed =
        toml::to_string_pretty(&train_args(&["--preset", "rellis"]).config().unwrap()).unwrap();
    assert!(printed.starts_with("preset = \"rellis\""), "{printed}");
    assert!(printed.contains("selection = \"validation_loss\""));
    let again = dir.path().join("again.toml");
    write(&again, &printed);
    assert_eq!(
        TrainConfig::from_toml_file(&again).unwrap(),
        Preset::Rellis.config()
    );

    // A typo is still refused with its key, preset or not; so is an unknown preset.
    write(&path, "preset = \"rellis\"\nepoch = 3\n");
    let e = TrainConfig::from_toml_file(&path).unwrap_err().to_string();
    assert!(e.contains("did you mean `epochs`?"), "{e}");
    write(&path, "preset = \"kitti\"\n");
    assert!(TrainConfig::from_toml_file(&path).is_err());
    assert!(TrainCli::try_parse_from(["train", "--preset", "kitti"]).is_err());
}

/// A RELLIS-3D root whose sequences hold `scans` copies of the real sample frame (symbolic
/// links, numbered from 0), with the real calibration and identity poses.
fn rellis_root(dir: &Path, sequences: &[(&str, usize)]) -> PathBuf {
    let root = dir.join("Rellis-3D");
    let scan = rellis_sample("000104.bin");
    let image = rellis_sample("frame000104-1581624663_149.jpg");
    for &(name, scans) in sequences {
        let seq = root.join(name);
        std::fs::create_dir_all(seq.join("os1_cloud_node_kitti_bin")).unwrap();
        std::fs::create_dir_all(seq.join("pylon_camera_node")).unwrap();
        for file in ["camera_info.txt", "transforms.yaml"] {
            std::fs::copy(rellis_sample(file), seq.join(file)).unwrap();
        }
        for id in 0..scans {
            let bin = seq.join(format!("os1_cloud_node_kitti_bin/{id:06}.bin"));
            std::os::unix::fs::symlink(&scan, bin).unwrap();
            let jpg = seq.join(format!("pylon_camera_node/frame{id:06}-1581624663_149.jpg"));
            std::os::unix::fs::symlink(&image, jpg).unwrap();
        }
        write(
            &seq.join("poses.txt"),
            "1 0 0 0 0 1 0 0 0 0 1 0\n".repeat(scans),
        );
    }
    root
}

fn names(source: &Source) -> Vec<String> {
    (0..source.len()).map(|i| source.frame_name(i)).collect()
}

#[test]
fn rellis_frame_windows_and_validation_frames_follow_the_reference() {
    let dir = TempDir::new("presets-windows");
    let root = rellis_root(dir.path(), &[("00000", 300), ("00004", 1200)]);
    let data = DataConfig {
        root: root.clone(),
        train_split: "00000".into(),
        ..Preset::Rellis.config().data
    };
    // Sequence 00000's window starts at scan 100 (of 300 here; it would end at 2535).
    let training = Source::open(&data, &data.train_split, true).unwrap();
    let train_names = names(&training);
    assert_eq!(train_names.len(), 200);
    assert_eq!(train_names[0], "00000_000100");
    assert_eq!(train_names[199], "00000_000299");
    // Validation: the first 1000 frames of sequence 00004's window [100, 1860).
    let val = Source::open_validation(&data).unwrap().unwrap();
    let val_names = names(&val);
    assert_eq!(val_names.len(), 1000);
    assert_eq!(val_names[0], "00004_000100");
    assert_eq!(val_names[999], "00004_001099");
    assert_eq!(
        val.flip_probability(),
        0.5,
        "the reference flips in validation too"
    );
    // Sequence 00004 as a test split: the whole window, cut here at the 1200 scans.
    let test = Source::open(&data, "00004", false).unwrap();
    assert_eq!(test.len(), 1100);
    assert_eq!(test.flip_probability(), 0.0);
    // Without the windows every scan is a frame.
    let all = DataConfig {
        reference_windows: false,
        ..data.clone()
    };
    assert_eq!(Source::open(&all, "00000", true).unwrap().len(), 300);
    let missing = DataConfig {
        val_split: "00003".into(),
        ..data
    };
    assert!(Source::open_validation(&missing).unwrap().is_none());
}

#[test]
fn rellis_model_best_is_chosen_by_the_validation_loss() {
    let dir = TempDir::new("presets-val-loss");
    let root = rellis_root(dir.path(), &[("00000", 102), ("00004", 103)]);
    // Small, and wide enough for RELLIS' bottom crop (1920 x 1200 -> 96 x 60, keep 48).
    let (h, w) = (48, 96);
    assert!(h >= min_input_size().0 && w >= min_input_size().1);
    let out = dir.path().join("run");
    let mut cfg = Preset::Rellis.config();
    cfg.data.root = root;
    cfg.data.train_split = "00000".into();
    cfg.data.val_frames = 2;
    (cfg.data.height, cfg.data.width) = (h, w);
    (cfg.epochs, cfg.max_steps_per_epoch) = (1, 1);
    cfg.out = out.clone();
    let summary = train(&cfg, true).unwrap();
    assert_eq!(summary.metric, SelectionMetric::ValidationLoss);
    let log = std::fs::read_to_string(out.join("log.jsonl")).unwrap();
    let epoch: serde_json::Value = log
        .lines()
        .map(|l| serde_json::from_str::<serde_json::Value>(l).unwrap())
        .find(|v| v["kind"] == "epoch")
        .unwrap();
    let v = &epoch["validation"];
    assert_eq!(v["frames"], 2);
    let loss = &v["loss"];
    let total = loss["total"].as_f64().unwrap();
    let weighted: f64 = [("ss", 1.0), ("se", 1.0), ("ce", 5.0), ("sn", 1.0)]
        .iter()
        .map(|(k, w)| w * loss[k].as_f64().unwrap())
        .sum();
    assert!(total.is_finite() && total > 0.0, "{loss}");
    assert!((total - weighted).abs() < 1e-9 * total, "{loss}");
    assert_eq!(epoch["metric"], "validation_loss");
    // serde_json's float parsing may land one ulp away from the value written.
    let near = |a: Option<f64>| a.is_some_and(|a| (a - total).abs() <= 1e-12 * total);
    assert!(
        near(epoch["value"].as_f64()),
        "{} vs {total}",
        epoch["value"]
    );
    assert!(
        near(summary.best_metric),
        "{:?} vs {total}",
        summary.best_metric
    );
    // It is the validation frames' loss, not the epoch's training mean.
    assert_ne!(epoch["mean_loss"]["total"].as_f64(), Some(total));
    assert!(out.join("model_best.safetensors").exists());
    eprintln!(
        "validation {loss}; training mean {}",
        epoch["mean_loss"]["total"]
    );
}

#[test]
fn the_validation_loss_is_measured_in_evaluation_mode_and_repeats() {
    let dir = TempDir::new("presets-val-mode");
    let root = rellis_root(dir.path(), &[("00004", 102)]);
    let data = DataConfig {
        root,
        height: 48,
        width: 96,
        ..Preset::Rellis.config().data
    };
    let val = Source::open_validation(&data).unwrap().unwrap();
    assert_eq!(val.len(), 2);
    let model = FtFoot::<f32>::new(ModelConfig::default()).unwrap();
    let cfg = ValidationLossConfig {
        weights: LossWeights::RELLIS,
        frame_statistics: false,
        seed: 4,
        epoch: 0,
        skip_bad_frames: false,
    };
    let first = validation_loss(&model, &val, &cfg).unwrap();
    let again = validation_loss(&model, &val, &cfg).unwrap();
    assert_eq!(first.frames, 2);
    assert_eq!(
        first.mean, again.mean,
        "the draws follow from seed, epoch and frame"
    );
    // Running statistics (fresh: mean 0, variance 1) against each frame's own: another loss.
    let by_frame = ValidationLossConfig {
        frame_statistics: true,
        ..cfg
    };
    let other = validation_loss(&model, &val, &by_frame).unwrap();
    assert!((other.mean.total - first.mean.total).abs() > 1e-6);
    // The pass leaves the running statistics as they were.
    assert_eq!(
        validation_loss(&model, &val, &cfg).unwrap().mean,
        first.mean
    );
    eprintln!(
        "validation loss, running statistics {:?}; frame statistics {:?}",
        first.mean, other.mean
    );
}

#[test]
fn orfd_validation_keeps_only_frames_with_a_footprint() {
    // The real ORFD sample has no poses, so a small procedural ORFD split stands in.
    let dir = TempDir::new("presets-orfd-val");
    let root = dir.path().join("world");
    let mut gen = GenerateConfig::small(Layout::Orfd, 24, 5, 60.0);
    gen.split = "validation".into();
    generate(&gen, &root, &|_| {}).unwrap();
    let data = DataConfig {
        root,
        height: 48,
        width: 80,
        ..Preset::Orfd.config().data
    };
    let every = Source::open_if_present(&data, "validation")
        .unwrap()
        .unwrap();
    let listed = Source::open_validation(&data).unwrap().unwrap();
    let with_footprint = |s: &Source, i: usize| {
        s.load_sample(i, false, 0)
            .unwrap()
            .footprint
            .is_some_and(|f| f.iter().any(|&v| v > 0))
    };
    let expected: Vec<String> = (0..every.len())
        .filter(|&i| with_footprint(&every, i))
        .map(|i| every.frame_name(i))
        .collect();
    assert!(
        expected.len() < every.len(),
        "some frame must lack a footprint"
    );
    assert_eq!(names(&listed), expected);
    eprintln!(
        "{} of {} validation frames have a footprint",
        expected.len(),
        every.len()
    );
    let plain = DataConfig {
        val_footprint_frames_only: false,
        ..data
    };
    assert_eq!(
        Source::open_validation(&plain).unwrap().unwrap().len(),
        every.len()
    );
}

#[test]
fn both_depth_rules_agree_away_from_occlusion_edges() {
    let calib = read_rellis_calibration(
        &rellis_sample("camera_info.txt"),
        &rellis_sample("transforms.yaml"),
    )
    .unwrap();
    let scan = read_scan(&rellis_sample("000104.bin"), 4).unwrap();
    let (h, w) = (1200, 1920);
    let depth = |points: &[LidarPoint], collision| project_depth(points, &calib, h, w, collision);
    let shuffle = Collision::ShuffledLastWrite { seed: 3 };
    // On the real scan no two points share a full-size pixel: the rules give the same image.
    let (nearest, shuffled) = (depth(&scan, Collision::Nearest), depth(&scan, shuffle));
    assert_eq!(nearest, shuffled);
    let measured = nearest.count_valid();
    assert!(measured > 5000, "{measured}");

    // An occluder: the points that land in columns 800..1100, copied halfway to the camera
    // along their rays, so that each copy hides its original on the same pixel.
    let projection = calib.projection();
    let rotation = calib.lidar_to_camera.fixed_view::<3, 3>(0, 0).into_owned();
    let centre = -(rotation.transpose() * calib.lidar_to_camera.fixed_view::<3, 1>(0, 3));
    let pixel = |p: &LidarPoint| {
        let v = Vector3::new(p.x as f64, p.y as f64, p.z as f64);
        project_homogeneous(&projection, &v, h, w).map(|hit| (hit.row * w + hit.col, hit.depth))
    };
    let mut points = scan.clone();
    for p in scan.iter().filter(|p| !p.is_empty_return()) {
        if pixel(p).is_some_and(|(k, _)| (800..1100).contains(&(k % w))) {
            let v = centre + (Vector3::new(p.x as f64, p.y as f64, p.z as f64) - centre) * 0.5;
            let (x, y, z) = (v.x as f32, v.y as f32, v.z as f32);
            points.push(LidarPoint {
                x,
                y,
                z,
                intensity: 0.0,
            });
        }
    }
    let (nearest, shuffled) = (depth(&points, Collision::Nearest), depth(&points, shuffle));
    // Every point's depth per pixel: an occlusion edge is a pixel whose points lie far apart.
    let mut hits: HashMap<usize, (f32, f32)> = HashMap::new();
    for (k, d) in points
        .iter()
        .filter(|p| !p.is_empty_return())
        .filter_map(pixel)
    {
        let d = d as f32;
        let e = hits.entry(k).or_insert((d, d));
        *e = (e.0.min(d), e.1.max(d));
    }
    let (mut surface, mut edges, mut differ) = (0, 0, 0);
    for (&k, &(near, far)) in &hits {
        let s = shuffled.metres[k];
        assert_eq!(nearest.metres[k], near, "the z-buffer keeps the nearest");
        assert!(
            near <= s && s <= far,
            "the last write is one of the pixel's points"
        );
        if far - near <= 0.05 {
            surface += 1;
            assert!((s - near).abs() <= 0.05);
        } else {
            edges += 1;
            differ += usize::from(s != near);
        }
    }
    assert_eq!(hits.len(), nearest.count_valid());
    assert!(
        surface > measured / 2,
        "{surface} surface pixels of {measured}"
    );
    // Behind the occluder the shuffle keeps the far point about half the time.
    assert!(edges > 500, "{edges}");
    let share = differ as f64 / edges as f64;
    assert!((0.35..0.65).contains(&share), "{differ} of {edges}");
    // The network's channel (400 x 640, metres / 48): the same outside the occluder's columns.
    let small = |d| DepthScale::RELLIS.apply_image(&downscale_sparse(d, 400, 640));
    let (a, b) = (small(&nearest), small(&shuffled));
    let outside = |k: &usize| !(266..367).contains(&(k % 640));
    let away = (0..a.len()).filter(outside).filter(|&k| a[k] > 0.0).count();
    assert!(away > 1000);
    assert!((0..a.len()).filter(outside).all(|k| a[k] == b[k]));
    let inside_differ = (0..a.len())
        .filter(|&k| !outside(&k) && a[k] != b[k])
        .count();
    assert!(inside_differ > 0);
    eprintln!(
        "real scan: {measured} pixels, identical; with the occluder: {surface} surface \
         pixels agree, {differ} of {edges} occluded pixels differ; 400x640: {away} pixels away \
         from it agree, {inside_differ} behind it differ"
    );
}

#[test]
fn eval_offers_the_reference_offline_scoring() {
    let parse = |extra: &[&str]| {
        let argv = ["eval", "--checkpoint", "c", "--out", "o"];
        EvalCli::try_parse_from(argv.iter().chain(extra)).map(|c| c.args.scoring)
    };
    assert_eq!(parse(&[]).unwrap(), Scoring::Threshold);
    assert_eq!(
        parse(&["--scoring", "reference-offline"]).unwrap(),
        Scoring::ReferenceOffline
    );
    assert!(parse(&["--scoring", "p1"]).is_err());
}
