//! Tiny hand-written datasets in both layouts, generated into temp dirs: round trips through
//! the loaders, and every bad-input case giving its typed error, named skip or report entry.

mod data_support;

use std::path::{Path, PathBuf};
use std::sync::Arc;

use data_support::{write, TempDir};
use ftfoot::data::{
    footprint_mask, DataError, DepthImage, EpochLoader, FootprintConfig, FrameSource, LidarPoint,
    LoaderConfig, NormalConfig, OrfdConfig, OrfdDataset, Problem, RellisConfig, RellisDataset,
    SampleConfig,
};
use ftfoot::formats::kitti_scan::{read_scan, write_scan};
use ftfoot::formats::poses::{format_poses, read_kitti_poses, PoseDigits, PoseFormat};
use ftfoot::formats::FormatError;
use nalgebra::{Matrix3, Matrix4, Rotation3, UnitQuaternion};

/// The 4-value scan records of `points`.
fn records(points: &[LidarPoint]) -> Vec<[f32; 4]> {
    points.iter().map(LidarPoint::record).collect()
}

const W: u32 = 48;
const H: u32 = 30;
const F: f64 = 30.0;

fn gradient_rgb() -> image::RgbImage {
    image::RgbImage::from_fn(W, H, |x, y| image::Rgb([(x * 5) as u8, (y * 8) as u8, 128]))
}

fn straight_poses(n: usize, step: f64, axis: usize) -> Vec<Matrix4<f64>> {
    (0..n)
        .map(|i| {
            let mut p = Matrix4::identity();
            p[(axis, 3)] = i as f64 * step;
            p
        })
        .collect()
}

/// A RELLIS sequence of 3 frames: LiDAR x forward, y left, z up, ground 1.5 m below.
fn write_rellis(root: &Path) -> PathBuf {
    let seq = root.join("Rellis-3D").join("00000");
    // Camera axes (right, down, forward) expressed in the LiDAR frame, as columns.
    let camera_in_lidar = Rotation3::from_matrix_unchecked(Matrix3::new(
        0.0, 0.0, 1.0, -1.0, 0.0, 0.0, 0.0, -1.0, 0.0,
    ));
    let q = UnitQuaternion::from_rotation_matrix(&camera_in_lidar);
    let yaml = format!(
        "os1_cloud_node-pylon_camera_node:\n  q:\n    w: {}\n    x: {}\n    y: {}\n    z: {}\n  t:\n    x: 0.0\n    y: 0.0\n    z: 0.0\n",
        q.w, q.i, q.j, q.k
    );
    write(&seq.join("transforms.yaml"), yaml);
    write(
        &seq.join("camera_info.txt"),
        format!("{F} {F} {} {}\n", W / 2, H / 2),
    );
    write(
        &seq.join("poses.txt"),
        format_poses(
            &straight_poses(3, 0.5, 0),
            PoseFormat::Kitti,
            PoseDigits::RoundTrip,
        ),
    );
    let mut ground = Vec::new();
    for i in 0..60 {
        for j in -20..=20 {
            ground.push(LidarPoint {
                x: 2.0 + i as f32 * 0.25,
                y: j as f32 * 0.25,
                z: -1.5,
                intensity: 0.01,
            });
        }
    }
    ground.push(LidarPoint {
        x: 0.0,
        y: 0.0,
        z: 0.0,
        intensity: 0.0,
    });
    for frame in 0..3 {
        let image = seq
            .join("pylon_camera_node")
            .join(format!("frame{frame:06}-158162465{frame}_750.jpg"));
        std::fs::create_dir_all(image.parent().unwrap()).unwrap();
        gradient_rgb().save(&image).unwrap();
        let scan = seq
            .join("os1_cloud_node_kitti_bin")
            .join(format!("{frame:06}.bin"));
        std::fs::create_dir_all(scan.parent().unwrap()).unwrap();
        write_scan(&scan, &records(&ground)).unwrap();
    }
    seq
}

fn rellis_config() -> RellisConfig {
    let mut cfg = RellisConfig::reference();
    cfg.sample = SampleConfig {
        height: 8,
        width: 16,
        normal_splat: 1,
        flip_probability: 0.0,
        ..SampleConfig::rellis()
    };
    cfg.footprint = Some(FootprintConfig {
        centre: [3.0, 0.0, -1.5],
        ..FootprintConfig::rellis()
    });
    cfg.normals = NormalConfig::metric();
    cfg
}

#[test]
fn rellis_fixture_round_trip() {
    let dir = TempDir::new("rellis-fixture");
    let seq = write_rellis(dir.path());
    let dataset = RellisDataset::open(&dir.path().join("Rellis-3D"), rellis_config()).unwrap();
    assert!(dataset.report().is_clean(), "{}", dataset.report());
    assert_eq!((dataset.len(), dataset.report().frames_with_poses), (3, 3));

    // The dataset's footprint is the direct computation.
    let calib = dataset.calibration(0).unwrap().clone();
    let poses = read_kitti_poses(&seq.join("poses.txt")).unwrap();
    let direct = footprint_mask(
        &poses,
        0,
        &calib,
        (H as usize, W as usize),
        dataset.config().footprint.as_ref().unwrap(),
    )
    .unwrap();
    assert!(direct.count() > 8, "{}", direct.count());
    assert_eq!(dataset.footprint(0).unwrap().unwrap(), direct);
    // The ground point 3.25 m straight ahead lands at v = 15 + 1.5 * F / 3.25 = 28.8, u = 24.
    let depth = dataset.depth(0, 0).unwrap();
    assert!(
        (depth.at(28, 24) - 3.25).abs() < 1e-2,
        "{}",
        depth.at(28, 24)
    );

    let sample = dataset.load_sample(0, false, 0).unwrap();
    assert_eq!(
        (sample.height, sample.width, sample.rgbd.len()),
        (8, 16, 4 * 8 * 16)
    );
    let fp = sample.footprint.as_ref().unwrap();
    assert!(fp[7 * 16 + 8] == 1 && fp[7 * 16] == 0, "{fp:?}");
    // Metric ground normals point up toward the camera: n_row = -1.
    let valid: Vec<usize> = (0..128).filter(|&i| sample.normal_valid[i] != 0).collect();
    assert!(valid.len() > 20);
    let normal = |i: usize| {
        [
            sample.normals[i],
            sample.normals[128 + i],
            sample.normals[256 + i],
        ]
    };
    let bad: Vec<(usize, [f32; 3])> = valid
        .iter()
        .map(|&i| (i, normal(i)))
        .filter(|(_, n)| (n[0] + 1.0).abs() > 1e-3)
        .collect();
    assert!(bad.is_empty(), "{bad:?}");

    // Preparing every frame fills the cache without errors.
    assert!(ftfoot::data::prepare_all(&dataset, || ()).is_empty());
    // Cached files exist and a reopened dataset reads exactly the same sample.
    let cache = dir.path().join("Rellis-3D-custom").join("00000");
    for frame in ["000000", "000001", "000002"] {
        assert!(cache.join(format!("depth/{frame}.png")).is_file());
    }
    let reopened = RellisDataset::open(&dir.path().join("Rellis-3D"), rellis_config()).unwrap();
    assert_eq!(reopened.load_sample(0, false, 0).unwrap(), sample);
    assert!(cache.read_dir().unwrap().any(|e| e
        .unwrap()
        .file_name()
        .to_string_lossy()
        .starts_with("foot_print")));
}

#[test]
fn writers_and_readers_round_trip() {
    let dir = TempDir::new("round-trip");
    let points = vec![
        LidarPoint {
            x: 1.5,
            y: -2.25,
            z: 0.125,
            intensity: 0.5,
        },
        LidarPoint {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            intensity: 0.0,
        },
    ];
    let scan = dir.path().join("s.bin");
    write_scan(&scan, &records(&points)).unwrap();
    assert_eq!(read_scan(&scan, 4).unwrap(), points);
    let mut depth = DepthImage::empty(3, 4);
    depth.metres[5] = 12.5;
    depth.metres[11] = 0.00390625;
    let png = dir.path().join("d.png");
    depth.write_png(&png).unwrap();
    assert_eq!(DepthImage::read_png(&png).unwrap(), depth);
}

#[test]
fn rellis_bad_inputs_are_typed_errors_skips_or_reported() {
    let dir = TempDir::new("rellis-bad");
    let seq = write_rellis(dir.path());
    let root = dir.path().join("Rellis-3D");
    // An image without its scan is a bad frame naming the scan; skipping leaves it out.
    let orphan = seq.join("pylon_camera_node/frame000009-1581624659_750.jpg");
    gradient_rgb().save(&orphan).unwrap();
    match RellisDataset::open(&root, rellis_config()) {
        Err(DataError::Format(FormatError::Read { path, .. })) => {
            assert!(path.ends_with("os1_cloud_node_kitti_bin/000009.bin"))
        }
        other => panic!("{:?}", other.map(|d| d.len())),
    }
    let mut skipping = rellis_config();
    skipping.skip_bad_frames = true;
    let dataset = RellisDataset::open(&root, skipping.clone()).unwrap();
    assert_eq!(dataset.len(), 3);
    let skipped = dataset.skipped_at_open();
    assert_eq!(skipped.len(), 1);
    assert_eq!(skipped[0].name, "00000_000009");
    assert!(skipped[0].error.contains("000009.bin"), "{skipped:?}");
    std::fs::remove_file(&orphan).unwrap();

    // A scan without an image is normal for RELLIS and only reported, but it is a fourth
    // scan for three poses: with footprints wanted, an error naming both counts.
    let one_point = [LidarPoint {
        x: 3.0,
        y: 0.0,
        z: -1.5,
        intensity: 0.0,
    }];
    write_scan(
        &seq.join("os1_cloud_node_kitti_bin/000003.bin"),
        &records(&one_point),
    )
    .unwrap();
    match RellisDataset::open(&root, skipping) {
        Err(
            e @ DataError::PoseCount {
                poses: 3,
                frames: 4,
                ..
            },
        ) => assert!(
            e.to_string().contains("poses.txt: 3 poses for 4 scans"),
            "{e}"
        ),
        other => panic!("{:?}", other.map(|d| d.len())),
    }
    let mut no_footprints = rellis_config();
    no_footprints.footprint = None;
    let report = RellisDataset::open(&root, no_footprints)
        .unwrap()
        .report()
        .clone();
    assert!(
        report
            .problems
            .iter()
            .any(|p| matches!(p, Problem::ScansWithoutImage { count: 1, .. })),
        "{report}"
    );
    std::fs::remove_file(seq.join("os1_cloud_node_kitti_bin/000003.bin")).unwrap();

    // A malformed pose line names file and line.
    let good_poses = std::fs::read_to_string(seq.join("poses.txt")).unwrap();
    let broken: Vec<&str> = good_poses.lines().collect();
    write(
        &seq.join("poses.txt"),
        format!("{}\n1 2 3\n{}\n", broken[0], broken[2]),
    );
    match RellisDataset::open(&root, rellis_config()) {
        Err(e @ DataError::Format(FormatError::Parse { line: 2, .. })) => {
            assert!(e.to_string().contains("poses.txt:2:"), "{e}")
        }
        other => panic!("{:?}", other.map(|d| d.len())),
    }
    write(&seq.join("poses.txt"), good_poses);

    // A truncated scan and a corrupt image are typed errors naming the file.
    let dataset = Arc::new(RellisDataset::open(&root, rellis_config()).unwrap());
    std::fs::write(seq.join("os1_cloud_node_kitti_bin/000001.bin"), [0u8; 17]).unwrap();
    match dataset.load_sample(1, false, 0) {
        Err(DataError::Format(FormatError::TruncatedScan {
            path,
            bytes: 17,
            point_bytes: 16,
        })) => assert!(path.ends_with("000001.bin")),
        other => panic!("{other:?}"),
    }
    std::fs::write(
        seq.join("pylon_camera_node/frame000002-1581624652_750.jpg"),
        b"not a jpeg at all",
    )
    .unwrap();
    match dataset.load_sample(2, false, 0) {
        Err(e @ DataError::Format(FormatError::Decode { .. } | FormatError::Read { .. })) => {
            assert!(e.to_string().contains("frame000002"), "{e}")
        }
        other => panic!("{other:?}"),
    }
    // Training can skip them and count them.
    let cfg = LoaderConfig {
        skip_bad_frames: true,
        prefetch: 2,
        ..LoaderConfig::default()
    };
    let mut loader = EpochLoader::new(dataset.clone(), &cfg, 0);
    let loaded: Vec<String> = loader.by_ref().map(|s| s.unwrap().name).collect();
    assert_eq!(loaded, vec!["00000_000000".to_string()]);
    assert_eq!(loader.skipped().len(), 2);

    // Unreadable calibration is an error naming file and line.
    write(&seq.join("camera_info.txt"), "2813.6 oops 969.2 624.0\n");
    match RellisDataset::open(&root, rellis_config()) {
        Err(e @ DataError::Format(FormatError::Parse { line: 1, .. })) => {
            assert!(e.to_string().contains("camera_info.txt:1:"), "{e}")
        }
        other => panic!("{:?}", other.map(|d| d.len())),
    }
    // A root without sequences is an error.
    assert!(matches!(
        RellisDataset::open(dir.path(), rellis_config()),
        Err(DataError::Layout { .. })
    ));
}

const STAMPS: [&str; 3] = ["1623721491895", "1623721491995", "1623721492095"];

/// An ORFD training split of 3 frames: LiDAR x left, y forward, z up; ground 1.25 m below.
fn write_orfd(root: &Path) -> PathBuf {
    let split = root.join("Final_Dataset").join("training");
    let calib = format!(
        "cam_K: {F} 0.0 {} 0.0 {F} {} 0.0 0.0 1.0 \ncam_RT: 1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1 \nlidar_R: -1 0 0 0 0 -1 0 1 0 \nlidar_T: 0 0 0 ",
        W / 2,
        H / 2
    );
    let cy = (H / 2) as f64;
    let depth = image::ImageBuffer::<image::Luma<u16>, Vec<u16>>::from_fn(W, H, |_, y| {
        let v = y as f64 + 0.5;
        let metres = if v > cy + 1.0 && y % 2 == 0 {
            1.25 * F / (v - cy)
        } else {
            0.0
        };
        image::Luma([(metres * 256.0).round() as u16])
    });
    let gt = image::GrayImage::from_fn(W, H, |_, y| {
        image::Luma([if y > H / 2 { 255 } else { 128 }])
    });
    for ts in STAMPS {
        write(&split.join("calib").join(format!("{ts}.txt")), &calib);
        for sub in ["image_data", "sparse_depth", "gt_image"] {
            std::fs::create_dir_all(split.join(sub)).unwrap();
        }
        gradient_rgb()
            .save(split.join("image_data").join(format!("{ts}.png")))
            .unwrap();
        depth
            .save(split.join("sparse_depth").join(format!("{ts}.png")))
            .unwrap();
        gt.save(split.join("gt_image").join(format!("{ts}_fillcolor.png")))
            .unwrap();
    }
    let csv: String = straight_poses(3, 2.0, 1)
        .iter()
        .map(|p| {
            p.transpose()
                .iter()
                .map(|v| v.to_string())
                .collect::<Vec<_>>()
                .join(",")
                + "\n"
        })
        .collect();
    write(
        &root.join("ORFD-custom/training/pose/pose_16237214.csv"),
        csv,
    );
    split
}

fn orfd_config() -> OrfdConfig {
    let mut cfg = OrfdConfig::reference("training");
    cfg.sample = SampleConfig {
        height: 10,
        width: 16,
        flip_probability: 0.0,
        ..SampleConfig::orfd()
    };
    cfg
}

#[test]
fn orfd_fixture_round_trip() {
    let dir = TempDir::new("orfd-fixture");
    write_orfd(dir.path());
    let mut dataset = OrfdDataset::open(dir.path(), orfd_config()).unwrap();
    assert!(dataset.report().is_clean(), "{}", dataset.report());
    assert_eq!(dataset.report().frames_with_poses, 3);
    // Poses 2 m apart. The last frame's footprint has only its own pose: a disk 0.5 m ahead,
    // which a camera 1.25 m up with a 30 px focal length sees below the image; frames 0 and
    // 1 see the next poses' disks 2.5 m and 4.5 m ahead.
    assert_eq!(dataset.retain_frames_with_footprint().unwrap(), 1);
    assert_eq!(dataset.len(), 2);
    let sample = dataset.load_sample(0, false, 0).unwrap();
    assert_eq!(sample.name, STAMPS[0]);
    let fp = sample.footprint.as_ref().unwrap();
    assert!(fp.contains(&1));
    let gt = sample.freespace.as_ref().unwrap();
    assert_eq!((gt.height, gt.width), (H as usize, W as usize));
    assert_eq!(
        (gt.at(29, 0), gt.at(0, 0)),
        (1, 0),
        "255 is traversable, 128 is not"
    );
    // ORFD depth is metres / 256.
    let plane = 10 * 16;
    let d = sample.rgbd[3 * plane + 9 * 16 + 8];
    assert!(d > 0.0 && d * 256.0 < 3.0, "{d}");
    assert!(sample.normal_valid.contains(&1));
    assert!(dir
        .path()
        .join("ORFD-custom/training/foot_print")
        .join(format!("{}.png", STAMPS[0]))
        .is_file());
}

#[test]
fn orfd_bad_inputs_are_typed_errors_skips_or_reported() {
    let dir = TempDir::new("orfd-bad");
    let split = write_orfd(dir.path());
    std::fs::remove_file(split.join("calib").join(format!("{}.txt", STAMPS[1]))).unwrap();
    std::fs::remove_file(
        split
            .join("gt_image")
            .join(format!("{}_fillcolor.png", STAMPS[2])),
    )
    .unwrap();
    // A missing calibration is a bad frame naming the file; skipping leaves the frame out.
    match OrfdDataset::open(dir.path(), orfd_config()) {
        Err(DataError::Format(FormatError::Read { path, .. })) => {
            assert!(path.ends_with(format!("calib/{}.txt", STAMPS[1])))
        }
        other => panic!("{:?}", other.map(|d| d.len())),
    }
    let mut skipping = orfd_config();
    skipping.skip_bad_frames = true;
    let dataset = OrfdDataset::open(dir.path(), skipping.clone()).unwrap();
    let skipped = dataset.skipped_at_open();
    assert_eq!(skipped.len(), 1);
    assert_eq!(skipped[0].name, STAMPS[1]);
    assert!(
        skipped[0]
            .error
            .contains(&format!("calib/{}.txt", STAMPS[1])),
        "{skipped:?}"
    );
    // Missing ground truth is optional: reported, the frame kept.
    let report = dataset.report();
    assert!(
        report
            .problems
            .iter()
            .any(|p| matches!(p, Problem::MissingOptional { frame, .. } if frame == STAMPS[2])),
        "{report}"
    );
    assert_eq!(dataset.len(), 2);
    assert!(dataset
        .load_sample(1, false, 0)
        .unwrap()
        .freespace
        .is_none());

    // A calibration line with a number missing names the file and line.
    write(
        &split.join("calib").join(format!("{}.txt", STAMPS[0])),
        "cam_K: 1 0 0 0 1 0 0 0 \n",
    );
    match dataset.load_sample(0, false, 0) {
        Err(DataError::Format(FormatError::Parse { path, line: 1, .. })) => {
            assert!(path.ends_with(format!("{}.txt", STAMPS[0])))
        }
        other => panic!("{other:?}"),
    }
    // A pose file with the wrong number of lines is an error naming both counts, also
    // when skipping bad frames: it misplaces every footprint of its sequence.
    write(
        &dir.path()
            .join("ORFD-custom/training/pose/pose_16237214.csv"),
        "1,0,0,0,0,1,0,0,0,0,1,0,0,0,0,1\n",
    );
    match OrfdDataset::open(dir.path(), skipping) {
        Err(
            e @ DataError::PoseCount {
                poses: 1,
                frames: 3,
                ..
            },
        ) => assert!(e.to_string().contains("pose_16237214.csv"), "{e}"),
        other => panic!("{:?}", other.map(|d| d.len())),
    }
    // A missing split is an error.
    let mut cfg = orfd_config();
    cfg.split = "validation".into();
    assert!(matches!(
        OrfdDataset::open(dir.path(), cfg),
        Err(DataError::Layout { .. })
    ));
}

#[test]
fn rellis_frame_selection_follows_the_reference_keys() {
    let dir = TempDir::new("rellis-select");
    write_rellis(dir.path());
    let root = dir.path().join("Rellis-3D");
    let names = |cfg: RellisConfig| {
        let d = RellisDataset::open(&root, cfg).unwrap();
        (0..d.len()).map(|i| d.frame_name(i)).collect::<Vec<_>>()
    };
    let mut cfg = rellis_config();
    cfg.load_interval = 2;
    assert_eq!(names(cfg.clone()), ["00000_000000", "00000_000002"]);
    cfg.max_frames = Some(1);
    assert_eq!(names(cfg), ["00000_000000"]);
    // Sequence 0's reference window starts at scan 100: none of the 3 scans is inside.
    let mut cfg = rellis_config();
    cfg.reference_windows = true;
    assert!(names(cfg).is_empty());
    let mut cfg = rellis_config();
    cfg.sequences = vec!["00001".into()];
    assert!(matches!(
        RellisDataset::open(&root, cfg),
        Err(DataError::Layout { .. })
    ));
}

#[test]
fn rellis_reference_depth_mode_is_not_cached() {
    let dir = TempDir::new("rellis-shuffle");
    write_rellis(dir.path());
    let mut cfg = rellis_config();
    cfg.collision = ftfoot::data::Collision::ShuffledLastWrite { seed: 9 };
    let dataset = RellisDataset::open(&dir.path().join("Rellis-3D"), cfg).unwrap();
    let depth = dataset.depth(0, 1).unwrap();
    assert!(depth.count_valid() > 100);
    let cache = dir
        .path()
        .join("Rellis-3D-custom")
        .join("00000")
        .join("depth");
    assert!(
        !cache.exists(),
        "a random draw must not be frozen in the cache"
    );
    // The flat ground has one point per pixel at most here, so any order gives the z-buffer.
    let nearest = RellisDataset::open(&dir.path().join("Rellis-3D"), rellis_config())
        .unwrap()
        .depth(0, 0)
        .unwrap();
    assert_eq!(depth.count_valid(), nearest.count_valid());
    let cache = dir
        .path()
        .join("Rellis-3D-custom")
        .join("00000")
        .join("depth");
    assert!(
        cache.join("000000.png").is_file(),
        "z-buffer depth is cached"
    );
    assert_eq!(
        std::fs::read_dir(&cache).unwrap().count(),
        2,
        "000000.png and settings.txt only"
    );
}
