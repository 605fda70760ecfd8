//! The loaders read what the procedural world writes, and footprints computed by the loader
//! from the world's poses land where the world's ground truth says the platform can drive.

use std::path::{Path, PathBuf};

use ftfoot::data::{
    DataConfig, FootprintHeights, FrameSource, NormalConfig, NormalTargets, OrfdConfig,
    OrfdDataset, RellisConfig, RellisDataset, Source,
};
use ftfoot::world::{generate, GenerateConfig, Layout};

fn small(layout: Layout, frames: usize) -> GenerateConfig {
    GenerateConfig::small(layout, frames, 3, 80.0)
}

/// The ORFD training split under `root` at 90x160, footprints 1.25 m below each future pose,
/// `footprint_width_m` wide (`None`: the 0.5 m disk).
fn training_below_poses(root: &Path, footprint_width_m: Option<f64>) -> OrfdDataset {
    let data = DataConfig {
        root: root.to_path_buf(),
        height: 90,
        width: 160,
        footprint_heights: FootprintHeights::Poses,
        footprint_width_m,
        ..DataConfig::default()
    };
    match Source::open(&data, "training", false).unwrap() {
        Source::Orfd(ds) => ds,
        _ => panic!("an ORFD source"),
    }
}

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("ftfoot-loaders-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

#[test]
fn orfd_loader_reads_the_world_and_footprints_land_on_traversable_ground() {
    let out = temp_dir("orfd");
    generate(&small(Layout::Orfd, 40), &out, &|_| {}).unwrap();
    let mut cfg = OrfdConfig::reference("training");
    cfg.sample.height = 90;
    cfg.sample.width = 160;
    let ds = OrfdDataset::open(&out, cfg).unwrap();
    assert_eq!(ds.len(), 40);
    assert!(
        ds.report().problems.is_empty(),
        "{:?}",
        ds.report().problems
    );
    let s = ds.load_sample(0, false, 0).unwrap();
    assert_eq!(s.rgbd.len(), 4 * 90 * 160);
    assert!(
        s.rgbd[3 * 90 * 160..].iter().any(|d| *d > 0.0),
        "depth channel is empty"
    );
    assert!(
        s.normal_valid.iter().any(|v| *v > 0),
        "no normal ground truth"
    );
    assert!(s.freespace.is_some());

    // The ground region leaves the sky out.
    let (_, ground) = ds.ground_truth(0).unwrap().unwrap();
    assert!(ground.count() > 0 && ground.count() < ground.data.len());

    // Footprints land on traversable ground: the reference's flat plane mostly, the template
    // below each future pose (for hilly ground) nearly always, and never less often.
    let count = |ds: &OrfdDataset| {
        let (mut foot, mut on_ground) = (0usize, 0usize);
        for i in 0..ds.len() {
            let (Some(f), Some(truth)) = (ds.footprint(i).unwrap(), ds.freespace(i).unwrap())
            else {
                continue;
            };
            for (a, b) in f.data.iter().zip(&truth.data) {
                if *a > 0 {
                    foot += 1;
                    on_ground += (*b > 0) as usize;
                }
            }
        }
        assert!(foot > 500, "only {foot} footprint pixels");
        (foot, on_ground as f64 / foot as f64)
    };
    let (_, flat) = count(&ds);
    let (disk_pixels, poses) = count(&training_below_poses(&out, None));
    assert!(
        flat >= 0.6 && poses >= 0.95 && poses >= flat,
        "traversable footprint pixels: {:.1}% flat, {:.1}% below the poses",
        100.0 * flat,
        100.0 * poses
    );
    // As wide as the Warthog (1.38 m, 2.8 times the disk): more pixels, still on the ground
    // the route keeps clear around the platform.
    let (wide_pixels, wide) = count(&training_below_poses(&out, Some(1.38)));
    assert!(
        wide_pixels > 2 * disk_pixels && wide >= 0.95,
        "{wide_pixels} wide footprint pixels against {disk_pixels}, {:.1}% traversable",
        100.0 * wide
    );
    std::fs::remove_dir_all(&out).unwrap();
}

#[test]
fn metric_normal_targets_are_camera_space_and_cached_apart() {
    let out = temp_dir("metric-normals");
    generate(&small(Layout::Orfd, 4), &out, &|_| {}).unwrap();
    let open = |normal_targets| {
        let data = DataConfig {
            root: out.clone(),
            height: 90,
            width: 160,
            normal_targets,
            ..DataConfig::default()
        };
        match Source::open(&data, "training", false).unwrap() {
            Source::Orfd(ds) => ds,
            _ => panic!("an ORFD source"),
        }
    };
    // The reference's normals first, so that their cache files exist when the metric ones are
    // asked for.
    let reference = open(NormalTargets::Reference).normals(0).unwrap();
    let metric_ds = open(NormalTargets::Metric);
    let metric = metric_ds.normals(0).unwrap();
    assert_eq!(
        metric,
        metric_ds.normals_with(0, &NormalConfig::metric()).unwrap()
    );
    assert!(metric.len() > 100, "only {} metric normals", metric.len());
    assert_ne!(metric, reference);
    // The camera looks 6 deg down at mostly gentle ground: metric normals point up the image
    // (n_row near -1) for most measured pixels.
    let up = metric.iter().filter(|p| p.normal[0] < -0.8).count();
    assert!(
        up * 2 > metric.len(),
        "{up} of {} metric normals point up",
        metric.len()
    );
    std::fs::remove_dir_all(&out).unwrap();
}

#[test]
fn rellis_loader_reads_the_world() {
    let out = temp_dir("rellis");
    generate(&small(Layout::Rellis, 40), &out, &|_| {}).unwrap();
    let mut cfg = RellisConfig::reference();
    cfg.sample.height = 90;
    cfg.sample.width = 160;
    cfg.sample.crop_bottom = false;
    let ds = RellisDataset::open(&out, cfg).unwrap();
    assert_eq!(ds.len(), 40);
    assert!(
        ds.report().problems.is_empty(),
        "{:?}",
        ds.report().problems
    );
    let s = ds.load_sample(0, true, 0).unwrap();
    assert!(s.flipped);
    assert_eq!(s.normals.len(), 3 * 90 * 160);
    assert!(s
        .footprint
        .as_ref()
        .is_some_and(|f| f.iter().any(|v| *v > 0)));
    // The loader caches beside the root, in `<root>-custom`, as the reference does.
    let mut cache = out.clone().into_os_string();
    cache.push("-custom");
    std::fs::remove_dir_all(&cache).unwrap();
    std::fs::remove_dir_all(&out).unwrap();
}

#[test]
fn an_orfd_split_holds_drives_on_several_maps() {
    // Drive 0 on map 1 and drive 1 on map 2 into one training split, and each map's drive alone.
    let [merged, alone_1, alone_2] = ["drives", "drive-alone-1", "drive-alone-2"].map(temp_dir);
    let drive = |seed: u64, drive: usize| GenerateConfig {
        seed,
        drive,
        ..small(Layout::Orfd, 12)
    };
    generate(&drive(1, 0), &merged, &|_| {}).unwrap();
    generate(&drive(2, 1), &merged, &|_| {}).unwrap();
    generate(&drive(1, 0), &alone_1, &|_| {}).unwrap();
    generate(&drive(2, 0), &alone_2, &|_| {}).unwrap();

    let [both, one_1, one_2] = [&merged, &alone_1, &alone_2].map(|r| training_below_poses(r, None));
    assert_eq!((both.len(), one_1.len(), one_2.len()), (24, 12, 12));
    assert!(
        both.report().problems.is_empty(),
        "{:?}",
        both.report().problems
    );
    // Each drive's frames keep their own poses: every footprint of the split of two drives is
    // the one its drive gives alone (the last frames of drive 0 do not reach into drive 1).
    let footprint = |ds: &OrfdDataset, i| ds.footprint(i).unwrap().map(|m| m.data);
    let mut compared = 0;
    for i in 0..12 {
        assert_eq!(
            footprint(&both, i),
            footprint(&one_1, i),
            "frame {i} of drive 0"
        );
        assert_eq!(
            footprint(&both, 12 + i),
            footprint(&one_2, i),
            "frame {i} of drive 1"
        );
        compared +=
            footprint(&both, i).is_some() as usize + footprint(&both, 12 + i).is_some() as usize;
    }
    assert!(compared >= 12, "only {compared} frames have a footprint");
    // Drive 1's own files sit in drive1/, drive 0's at the top, the frames' images side by side.
    let extras = merged.join("world").join("training");
    for dir in [extras.clone(), extras.join("drive1")] {
        assert!(dir.join("driven_path.csv").is_file() && dir.join("costmap/meta.json").is_file());
    }
    let classes = std::fs::read_dir(extras.join("class")).unwrap().count();
    assert_eq!(classes, 24);

    let rellis = GenerateConfig {
        drive: 1,
        ..small(Layout::Rellis, 2)
    };
    let err = generate(&rellis, &temp_dir("drive-rellis"), &|_| {}).unwrap_err();
    assert!(err.to_string().contains("drive"), "{err}");
    for dir in [merged, alone_1, alone_2] {
        std::fs::remove_dir_all(dir).unwrap();
    }
}
