//! Loaders against the real RELLIS-3D and ORFD sample files in `tests/fixtures/real`.

mod data_support;

use std::path::Path;

use data_support::{real_samples, TempDir};
use ftfoot::data::preprocess::depth::project_depth;
use ftfoot::data::{
    Collision, DataError, DepthImage, FrameSource, Problem, RellisConfig, RellisDataset,
};
use ftfoot::formats::calib::orfd::read_orfd_calibration;
use ftfoot::formats::calib::rellis::read_rellis_calibration;
use ftfoot::formats::image::read_gray;
use ftfoot::formats::kitti_scan::{read_point_labels, read_scan};
use nalgebra::Vector3;

fn rellis(name: &str) -> std::path::PathBuf {
    real_samples().join("rellis-3d").join(name)
}

fn orfd_dir() -> std::path::PathBuf {
    real_samples().join("orfd").join("y0613_1242")
}

/// Share of non-void LiDAR points whose class agrees with the label image where they land.
fn label_agreement(transforms: &Path) -> (usize, f64) {
    let calib = read_rellis_calibration(&rellis("camera_info.txt"), transforms).unwrap();
    let points = read_scan(&rellis("000104.bin"), 4).unwrap();
    let labels = read_point_labels(&rellis("000104.label")).unwrap();
    let image = read_gray(&rellis("frame000104-1581624663_149.png")).unwrap();
    assert_eq!((image.width, image.height), (1920, 1200));
    let (mut landed, mut agree) = (0usize, 0usize);
    for (p, &label) in points.iter().zip(&labels) {
        if p.is_empty_return() || label == 0 {
            continue;
        }
        let q = Vector3::new(p.x as f64, p.y as f64, p.z as f64);
        if let Some(hit) = calib.project(&q, 1200, 1920) {
            landed += 1;
            agree += usize::from(image.data[hit.row * 1920 + hit.col] as u16 == label);
        }
    }
    (landed, agree as f64 / landed.max(1) as f64)
}

#[test]
fn rellis_projection_agrees_with_the_label_image() {
    let points = read_scan(&rellis("000104.bin"), 4).unwrap();
    assert_eq!(points.len(), 131_072);
    assert_eq!(
        read_point_labels(&rellis("000104.label")).unwrap().len(),
        131_072
    );
    let (landed, agreement) = label_agreement(&rellis("transforms.yaml"));
    eprintln!(
        "{landed} labelled points in the image, {:.1}% agree",
        100.0 * agreement
    );
    assert!(landed > 5000, "only {landed} labelled points in the image");
    assert!(agreement >= 0.75, "label agreement {agreement:.3}");
}

#[test]
fn rellis_wrong_convention_is_detected() {
    // The same file read as if q were the LiDAR->camera rotation (no inverse) must fail the
    // check, proving the test can tell conventions apart.
    let dir = TempDir::new("rellis-conv");
    let text = std::fs::read_to_string(rellis("transforms.yaml")).unwrap();
    // Conjugating q (negating x, y, z) inverts the rotation only: the same error as
    // forgetting the inverse, up to the 0.2 m translation.
    let flipped = text
        .replace("x: 0.51206185", "x: -0.51206185")
        .replace("y: 0.49024953", "y: -0.49024953")
        .replace("z: -0.49228464", "z: 0.49228464");
    let path = dir.path().join("transforms.yaml");
    std::fs::write(&path, flipped).unwrap();
    let (_, agreement) = label_agreement(&path);
    eprintln!("wrong rotation: {:.1}% agree", 100.0 * agreement);
    assert!(
        agreement < 0.3,
        "a wrong rotation still agrees {agreement:.3}"
    );
}

#[test]
fn rellis_depth_from_the_scan_is_plausible() {
    let calib =
        read_rellis_calibration(&rellis("camera_info.txt"), &rellis("transforms.yaml")).unwrap();
    let points = read_scan(&rellis("000104.bin"), 4).unwrap();
    let depth = project_depth(&points, &calib, 1200, 1920, Collision::Nearest);
    let valid: Vec<f32> = depth.metres.iter().copied().filter(|&d| d > 0.0).collect();
    assert!(valid.len() > 5000, "{} pixels", valid.len());
    assert!(valid.iter().all(|&d| d > 0.5 && d < 120.0));
    // Nearest-wins never holds a farther value than the reference's random last write.
    let shuffled = project_depth(
        &points,
        &calib,
        1200,
        1920,
        Collision::ShuffledLastWrite { seed: 1 },
    );
    assert_eq!(shuffled.count_valid(), depth.count_valid());
    assert!(depth
        .metres
        .iter()
        .zip(&shuffled.metres)
        .all(|(a, b)| a <= b));
}

#[test]
fn orfd_calibration_parses_despite_trailing_spaces_and_no_final_newline() {
    let dir = orfd_dir().join("calib");
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        let raw = std::fs::read_to_string(&path).unwrap();
        assert!(
            !raw.ends_with('\n') && raw.contains(" \n"),
            "the sample has its quirks"
        );
        let calib = read_orfd_calibration(&path).unwrap();
        assert!((calib.intrinsics[(0, 0)] - 1487.752825).abs() < 1e-9);
        assert!((calib.intrinsics[(1, 2)] - 376.483801).abs() < 1e-9);
        // lidar_R is about a 180 degree yaw onto the car frame (y forward, as cam_RT maps car y
        // to the optical axis), so 10 m ahead is y = -10 in the LiDAR frame; it must land in
        // the 1280x720 image about 10 m deep, and the point behind must not.
        assert!(calib
            .project(&Vector3::new(0.0, 10.0, 0.0), 720, 1280)
            .is_none());
        let hit = calib.project(&Vector3::new(0.0, -10.0, 0.0), 720, 1280);
        let hit = hit.expect("a point ahead projects into the image");
        assert!(hit.depth > 8.0 && hit.depth < 12.0, "{hit:?}");
    }
}

#[test]
fn orfd_depth_decodes_to_metres() {
    let path = orfd_dir().join("dense_depth").join("1623721491895.png");
    let depth = DepthImage::read_png(&path).unwrap();
    assert_eq!((depth.height, depth.width), (720, 1280));
    let max = depth.metres.iter().copied().fold(0.0f32, f32::max);
    // Metres = value / 256: the farthest returns are near the Hesai's 100 m range (raw values
    // around 25,500); any other scale would put them far off.
    assert!(max > 90.0 && max < 101.0, "max {max} m");
    let share = depth.count_valid() as f64 / depth.metres.len() as f64;
    assert!((share - 0.83).abs() < 0.02, "{share}");
    let first_row = (0..720)
        .find(|&r| (0..1280).any(|c| depth.at(r, c) > 0.0))
        .unwrap();
    // The LiDAR sees nothing in the top ~100 rows (sky); a flipped or transposed decode
    // would move that band.
    assert!((95..120).contains(&first_row), "{first_row}");
    // An 8-bit image is not a depth image.
    let rgb = orfd_dir().join("image_data").join("1623721491895.png");
    assert!(DepthImage::read_png(&rgb).is_err());
}

#[test]
fn rellis_sample_loads_through_the_dataset_api() {
    // Lay the flat sample out as a RELLIS sequence (symlinks: no copy of the big files).
    let root = TempDir::new("rellis-real");
    let seq = root.path().join("Rellis-3D").join("00000");
    std::fs::create_dir_all(seq.join("pylon_camera_node")).unwrap();
    std::fs::create_dir_all(seq.join("os1_cloud_node_kitti_bin")).unwrap();
    let link = |from: &str, to: &Path| std::os::unix::fs::symlink(rellis(from), to).unwrap();
    link(
        "frame000104-1581624663_149.jpg",
        &seq.join("pylon_camera_node/frame000104-1581624663_149.jpg"),
    );
    link(
        "000104.bin",
        &seq.join("os1_cloud_node_kitti_bin/000104.bin"),
    );
    link("camera_info.txt", &seq.join("camera_info.txt"));
    link("transforms.yaml", &seq.join("transforms.yaml"));

    // The sample has no poses.txt: footprints cannot be made, which is an error naming it.
    let mut cfg = RellisConfig::reference();
    cfg.sample.flip_probability = 0.0;
    match RellisDataset::open(&root.path().join("Rellis-3D"), cfg.clone()) {
        Err(DataError::MissingPoses { path }) => assert!(path.ends_with("00000/poses.txt")),
        other => panic!("{:?}", other.map(|d| d.len())),
    }
    cfg.footprint = None;
    let dataset = RellisDataset::open(&root.path().join("Rellis-3D"), cfg).unwrap();
    assert_eq!(dataset.len(), 1);
    assert!(dataset.report().is_clean(), "{}", dataset.report());
    let sample = dataset.load_sample(0, false, 0).unwrap();
    assert_eq!(sample.name, "00000_000104");
    assert_eq!((sample.height, sample.width), (360, 640));
    assert_eq!(sample.rgbd.len(), 4 * 360 * 640);
    assert!(sample.footprint.is_none());
    let plane = 360 * 640;
    assert!(sample.rgbd[..3 * plane]
        .iter()
        .all(|&v| (0.0..1.0).contains(&v)));
    let depth = &sample.rgbd[3 * plane..];
    let measured = depth.iter().filter(|&&d| d > 0.0).count();
    assert!(
        measured > 2000 && depth.iter().all(|&d| d <= 1.0),
        "{measured}"
    );
    let valid = sample.normal_valid.iter().filter(|&&v| v != 0).count();
    assert!(valid > plane / 20, "{valid} valid normal pixels");
    // Valid normals are unit vectors with a non-positive depth component (toward the camera).
    for i in (0..plane)
        .filter(|&i| sample.normal_valid[i] != 0)
        .step_by(97)
    {
        let n = [
            sample.normals[i],
            sample.normals[plane + i],
            sample.normals[2 * plane + i],
        ];
        let norm = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
        assert!((norm - 1.0).abs() < 1e-4 && n[2] <= 0.0, "{n:?}");
    }
    // The second load reads the cache beside the root and gives the same sample.
    let cache = root.path().join("Rellis-3D-custom").join("00000");
    assert!(cache.join("surface_normal").join("000104.npy").is_file());
    assert!(cache.join("depth").join("000104.png").is_file());
    assert_eq!(dataset.load_sample(0, false, 0).unwrap(), sample);
}

#[test]
fn orfd_metric_normals_of_the_road_point_up() {
    use ftfoot::data::{estimate_normals, NormalConfig, PixelDepth};
    let ts = "1623721491895";
    let calib = read_orfd_calibration(&orfd_dir().join("calib").join(format!("{ts}.txt"))).unwrap();
    let depth =
        DepthImage::read_png(&orfd_dir().join("dense_depth").join(format!("{ts}.png"))).unwrap();
    // The ground in front of the car: bottom rows, every 4th pixel of the dense depth.
    let mut pixels = Vec::new();
    for row in (520..720).step_by(4) {
        for col in (0..1280).step_by(4) {
            let d = depth.at(row, col) as f64;
            if d > 0.0 {
                pixels.push(PixelDepth {
                    row: row as f64,
                    col: col as f64,
                    depth: d,
                });
            }
        }
    }
    let normals = estimate_normals(&pixels, &calib.intrinsics, &NormalConfig::metric());
    assert!(
        normals.len() > pixels.len() / 2,
        "{} of {}",
        normals.len(),
        pixels.len()
    );
    // The car's up axis seen from the camera is the third column of cam_RT's rotation,
    // reordered as (n_row = y, n_col = x, n_depth = z).
    let text = std::fs::read_to_string(orfd_dir().join("calib").join(format!("{ts}.txt"))).unwrap();
    let cam_rt: Vec<f32> = text
        .lines()
        .find_map(|l| l.strip_prefix("cam_RT:"))
        .unwrap()
        .split_whitespace()
        .map(|v| v.parse().unwrap())
        .collect();
    let cam_rt_up = [cam_rt[6], cam_rt[2], cam_rt[10]];
    let mut cosines: Vec<f32> = normals
        .iter()
        .filter(|n| (480..800).contains(&n.col))
        .map(|n| n.normal.iter().zip(&cam_rt_up).map(|(a, b)| a * b).sum())
        .collect();
    cosines.sort_by(f32::total_cmp);
    let median = cosines[cosines.len() / 2];
    eprintln!(
        "{} road normals, median cosine to up {median:.3}",
        cosines.len()
    );
    assert!(median > 15f32.to_radians().cos(), "median cosine {median}");
}

#[test]
fn orfd_sample_loads_through_the_dataset_api_in_the_sequence_layout() {
    use ftfoot::data::{OrfdConfig, OrfdDataset};
    // The official tree is <root>/<split>/<sequence>/...; the sample is one sequence.
    let root = TempDir::new("orfd-real");
    std::fs::create_dir_all(root.path().join("testing")).unwrap();
    std::os::unix::fs::symlink(orfd_dir(), root.path().join("testing").join("y0613_1242")).unwrap();
    let mut cfg = OrfdConfig::reference("testing");
    cfg.footprint = None;
    // The sample ships dense depth only; keep the normal estimation small (bottom 10%).
    cfg.depth_folder = "dense_depth".into();
    cfg.normal_skip_top_fraction = 0.9;
    cfg.sample.flip_probability = 0.0;
    cfg.cache_dir = Some(root.path().join("cache"));
    cfg.max_frames = Some(1);
    let dataset = OrfdDataset::open(root.path(), cfg).unwrap();
    let report = dataset.report();
    assert_eq!(report.frames, 1);
    let missing_gt = report
        .problems
        .iter()
        .filter(|p| matches!(p, Problem::MissingOptional { .. }))
        .count();
    assert_eq!(missing_gt, 3, "{report}");
    assert_eq!(dataset.frames()[0].sequence, "y0613_1242");
    let sample = dataset.load_sample(0, false, 0).unwrap();
    assert_eq!(
        (sample.name.as_str(), sample.height, sample.width),
        ("1623721491895", 360, 640)
    );
    let plane = 360 * 640;
    let depth = &sample.rgbd[3 * plane..];
    // ORFD depth channel = metres / 256: all below 100/256, and the dense depth fills most of
    // the lower half of the image.
    assert!(depth.iter().all(|&d| (0.0..0.4).contains(&d)));
    let lower = &depth[180 * 640..];
    let measured = lower.iter().filter(|&&d| d > 0.0).count();
    assert!(measured > lower.len() / 2, "{measured} of {}", lower.len());
    let valid_rows: Vec<usize> = (0..360)
        .filter(|&r| sample.normal_valid[r * 640..(r + 1) * 640].contains(&1))
        .collect();
    assert!(
        !valid_rows.is_empty() && valid_rows[0] >= 320,
        "normals only where asked: {valid_rows:?}"
    );
    assert!(sample.freespace.is_none() && sample.footprint.is_none());
    assert!(
        root.path()
            .join("cache/testing")
            .read_dir()
            .unwrap()
            .count()
            > 0
    );
}
