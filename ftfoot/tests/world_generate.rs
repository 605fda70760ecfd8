//! `generate` end to end on a small world: byte-identical output for the same options, the
//! RELLIS-3D and ORFD layouts with the formats the loaders expect, and the world's extras.

use ftfoot::world::writers::extras::ExtrasWriter;
use ftfoot::world::{generate, CameraConfig, GenerateConfig, Layout, LidarConfig, WorldConfig};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

fn small_config(layout: Layout, seed: u64) -> GenerateConfig {
    let mut cfg = GenerateConfig {
        seed,
        frames: 6,
        layout,
        world: WorldConfig {
            size_m: 60.0,
            cell_m: 0.1,
        },
        lidar: LidarConfig {
            beams: 16,
            columns: 128,
            ..LidarConfig::default()
        },
        ..GenerateConfig::default()
    };
    cfg.rig.camera = CameraConfig::orfd_like(160, 90);
    cfg
}

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("ftfoot-world-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// Every file under `root`, by relative path, with its bytes.
fn files(root: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    let mut out = BTreeMap::new();
    let mut stack = vec![root.to_path_buf()];
    while let Some(dir) = stack.pop() {
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                stack.push(path);
            } else {
                let rel = path.strip_prefix(root).unwrap().to_path_buf();
                out.insert(rel, std::fs::read(&path).unwrap());
            }
        }
    }
    out
}

#[test]
fn same_seed_gives_byte_identical_output_and_another_seed_does_not() {
    let (a, b, c) = (temp_dir("det-a"), temp_dir("det-b"), temp_dir("det-c"));
    generate(&small_config(Layout::Rellis, 4), &a, &|_| {}).unwrap();
    generate(&small_config(Layout::Rellis, 4), &b, &|_| {}).unwrap();
    generate(&small_config(Layout::Rellis, 5), &c, &|_| {}).unwrap();
    let (fa, fb, fc) = (files(&a), files(&b), files(&c));
    assert!(fa.len() > 40, "only {} files", fa.len());
    assert_eq!(fa.keys().collect::<Vec<_>>(), fb.keys().collect::<Vec<_>>());
    for (path, bytes) in &fa {
        assert!(
            bytes == &fb[path],
            "{} differs between identical runs",
            path.display()
        );
    }
    let jpg = Path::new("00000/pylon_camera_node/frame000003-1600000000_300.jpg");
    assert_ne!(fa[jpg], fc[jpg], "a different seed gave the same image");
    for d in [a, b, c] {
        std::fs::remove_dir_all(d).unwrap();
    }
}

#[test]
fn rellis_layout_has_the_reference_files_and_formats() {
    let out = temp_dir("rellis");
    let cfg = small_config(Layout::Rellis, 2);
    let summary = generate(&cfg, &out, &|_| {}).unwrap();
    assert_eq!(summary.frames, 6);
    let seq = out.join("00000");
    let img = image::open(seq.join("pylon_camera_node/frame000000-1600000000_000.jpg")).unwrap();
    assert_eq!((img.width(), img.height()), (160, 90));
    for k in 0..6 {
        let bin = std::fs::read(seq.join(format!("os1_cloud_node_kitti_bin/{k:06}.bin"))).unwrap();
        assert_eq!(
            bin.len(),
            16 * 128 * 16,
            "scan {k}: organised 16 x 128 points of 4 f32"
        );
    }
    let poses = std::fs::read_to_string(seq.join("poses.txt")).unwrap();
    assert_eq!(poses.lines().count(), 6);
    for line in poses.lines() {
        let v: Vec<f64> = line
            .split_whitespace()
            .map(|t| t.parse().unwrap())
            .collect();
        assert_eq!(v.len(), 12);
        // Rotation rows are unit vectors.
        for r in 0..3 {
            let n = (v[4 * r].powi(2) + v[4 * r + 1].powi(2) + v[4 * r + 2].powi(2)).sqrt();
            assert!((n - 1.0).abs() < 1e-5);
        }
    }
    let info = std::fs::read_to_string(seq.join("camera_info.txt")).unwrap();
    let k: Vec<f32> = info
        .split_whitespace()
        .map(|t| t.parse().unwrap())
        .collect();
    assert_eq!(k.len(), 4);
    assert!((k[0] - cfg.rig.camera.fx).abs() < 1e-3 && (k[3] - cfg.rig.camera.cy).abs() < 1e-3);
    let yaml = std::fs::read_to_string(seq.join("transforms.yaml")).unwrap();
    assert!(yaml.starts_with("os1_cloud_node-pylon_camera_node:\n  q:\n    w: "));
    for key in ["x", "y", "z"] {
        assert!(yaml.contains(&format!("    {key}: ")));
    }
    // Extras, in the sequence's own folder.
    let w = ExtrasWriter::dir(&out, &cfg.sequence);
    for p in ["warthog", "atv", "small"] {
        let t = image::open(w.join(format!("traversability/{p}/frame000000-1600000000_000.png")))
            .unwrap()
            .into_luma8();
        assert!(t.pixels().all(|px| [0, 128, 255].contains(&px.0[0])));
        assert!(w.join(format!("costmap/{p}.png")).exists());
    }
    let depth = image::open(w.join("depth/frame000005-1600000000_500.png")).unwrap();
    assert_eq!(depth.color(), image::ColorType::L16);
    // Decodes to metres: the nearest ground is a few metres ahead, nothing beyond 150 m.
    let metres: Vec<f32> = depth
        .into_luma16()
        .pixels()
        .map(|p| p.0[0] as f32 / 256.0)
        .collect();
    let max = metres.iter().copied().fold(0.0, f32::max);
    let min = metres
        .iter()
        .copied()
        .filter(|&d| d > 0.0)
        .fold(f32::MAX, f32::min);
    assert!(
        max <= 150.0 && min > 0.5 && min < 10.0,
        "depth range {min}..{max} m"
    );
    let path_csv = std::fs::read_to_string(w.join("driven_path.csv")).unwrap();
    assert_eq!(path_csv.lines().count(), 7);
    assert!(w.join("README.md").exists() && w.join("costmap/meta.json").exists());
    std::fs::remove_dir_all(out).unwrap();
}

#[test]
fn orfd_layout_has_the_reference_files_and_formats() {
    let out = temp_dir("orfd");
    let cfg = small_config(Layout::Orfd, 2);
    generate(&cfg, &out, &|_| {}).unwrap();
    let split = out.join("Final_Dataset/training");
    let ts = "1700000000200";
    let rgb = image::open(split.join(format!("image_data/{ts}.png"))).unwrap();
    assert_eq!(
        (rgb.width(), rgb.height(), rgb.color()),
        (160, 90, image::ColorType::Rgb8)
    );
    let sparse = image::open(split.join(format!("sparse_depth/{ts}.png")))
        .unwrap()
        .into_luma16();
    let dense = image::open(split.join(format!("dense_depth/{ts}.png")))
        .unwrap()
        .into_luma16();
    // Sparse LiDAR depth agrees with the dense ray-cast depth, except where beams pass
    // through reeds (class 35) that the camera sees.
    let class = image::open(ExtrasWriter::dir(&out, &cfg.split).join(format!("class/{ts}.png")))
        .unwrap()
        .into_luma8();
    let (mut lit, mut agree) = (0, 0);
    for ((s, d), c) in sparse.pixels().zip(dense.pixels()).zip(class.pixels()) {
        let (s, d) = (s.0[0] as f32 / 256.0, d.0[0] as f32 / 256.0);
        if s > 0.0 && c.0[0] != 35 {
            lit += 1;
            agree += ((s - d).abs() < 0.05 * d + 0.1) as usize;
        }
    }
    assert!(lit > 40, "{lit} sparse depth pixels off reeds");
    assert!(
        agree as f32 > 0.9 * lit as f32,
        "{agree} of {lit} sparse pixels agree"
    );
    let gt = image::open(split.join(format!("gt_image/{ts}_fillcolor.png"))).unwrap();
    assert_eq!(gt.color(), image::ColorType::L8);
    let calib = std::fs::read_to_string(split.join(format!("calib/{ts}.txt"))).unwrap();
    let lines: Vec<&str> = calib.split('\n').collect();
    let counts = [
        ("cam_K:", 9),
        ("cam_RT:", 16),
        ("lidar_R:", 9),
        ("lidar_T:", 3),
    ];
    assert_eq!(lines.len(), 4);
    for (line, (key, n)) in lines.iter().zip(counts) {
        assert!(
            line.starts_with(key) && line.ends_with(' '),
            "line {line:?}"
        );
        assert_eq!(line.split_whitespace().count(), n + 1);
    }
    let bin = std::fs::read(split.join(format!("lidar_data/{ts}.bin"))).unwrap();
    assert!(
        !bin.is_empty() && bin.len().is_multiple_of(20),
        "ORFD points are 5 f32"
    );
    let pose =
        std::fs::read_to_string(out.join("ORFD-custom/training/pose/pose_17000000.csv")).unwrap();
    assert_eq!(pose.lines().count(), 6);
    assert!(pose.lines().all(|l| l.split(',').count() == 16));
    std::fs::remove_dir_all(out).unwrap();
}

#[test]
fn splits_generated_into_one_root_keep_their_own_extras() {
    let out = temp_dir("splits");
    let mut routes = Vec::new();
    for (split, seed) in [("training", 2), ("validation", 3)] {
        let mut cfg = small_config(Layout::Orfd, seed);
        cfg.frames = 2;
        cfg.split = split.into();
        generate(&cfg, &out, &|_| {}).unwrap();
        routes.push((split, seed));
    }
    let read = |split: &str, file: &str| std::fs::read(ExtrasWriter::dir(&out, split).join(file));
    for (split, seed) in routes {
        let config = String::from_utf8(read(split, "generate.json").unwrap()).unwrap();
        assert!(
            config.contains(&format!("\"seed\": {seed}")),
            "{split}: {config}"
        );
    }
    for file in ["driven_path.csv", "costmap/warthog.png"] {
        assert_ne!(
            read("training", file).unwrap(),
            read("validation", file).unwrap(),
            "{file}"
        );
    }
    let _ = std::fs::remove_dir_all(&out);
}
